#include "omni/vio/estimator.h"

#include <chrono>
#include <cmath>
#include <numeric>

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <Eigen/Eigenvalues>

#include "estimator_state.h"
#include "schur.h"

namespace omni::vio {

Status EstimatorOptions::Validate() const {
  if (window < 3) return InvalidArgumentError("estimator.window must be >= 3");
  if (!(pixel_sigma > 0 && huber_px > 0 && outlier_px > 0)) return InvalidArgumentError("estimator: pixel thresholds must be > 0");
  if (max_iterations < 1 || !(max_solver_time_s >= 0)) return InvalidArgumentError("estimator: max_iterations must be >= 1, max_solver_time_s >= 0");
  if (!(function_tolerance > 0 && function_tolerance < 1)) return InvalidArgumentError("estimator.function_tolerance must be in (0, 1)");
  if (!(keyframe_max_interval_s > 0) || !(init_window_s > 0)) return InvalidArgumentError("estimator: intervals must be > 0");
  if (!(init_accel_bias_sigma > 0)) return InvalidArgumentError("estimator.init_accel_bias_sigma must be > 0");
  if (!(min_landmark_depth_m > 0 && max_landmark_depth_m > min_landmark_depth_m)) return InvalidArgumentError("estimator: bad landmark depth bounds");
  if (!(extrinsic_sigma_m > 0 && extrinsic_sigma_deg > 0)) return InvalidArgumentError("estimator: extrinsic_sigma_m and extrinsic_sigma_deg must be > 0");
  if (!(time_offset_sigma_s > 0 && max_time_offset_s > 0)) return InvalidArgumentError("estimator: time_offset_sigma_s and max_time_offset_s must be > 0");
  return Status::Ok();
}

Estimator::~Estimator() = default;

Result<std::unique_ptr<Estimator>> Estimator::Create(const Rig& rig, const std::vector<int>& cameras, double focal_px, const EstimatorOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  if (!rig.imu) {
    return FailedPreconditionError(
        "the rig has no IMU noise parameters (a Kalibr imu.yaml): a log imported without --imu has none. Give them with --imu IMU.yaml "
        "(the reference rig's: hw/omninxt/imu.yaml), or import again with --imu");
  }
  for (const RigCamera& c : rig.cameras) {
    if (!c.T_cam_imu) {
      return FailedPreconditionError(
          fmt::format("{} has no T_cam_imu (camera-IMU extrinsics): the camchain is a camera-only one (Kalibr's camchain.yaml, not "
                      "camchain-imucam.yaml). Give one that has them with --camchain FILE (omni calib run --imu makes it)",
                      c.name));
    }
  }
  std::unique_ptr<Estimator> e(new Estimator);
  e->rig_ = rig;
  e->cameras_ = cameras;
  e->focal_px_ = focal_px;
  e->o_ = o;
  for (int c : cameras) e->T_imu_cam_.push_back(rig.cameras[c].T_cam_imu->Inverse());
  e->T_imu_cam_calib_ = e->T_imu_cam_;
  for (const SE3& T : e->T_imu_cam_) {
    std::array<double, 7> x;
    const Eigen::Quaterniond q = T.so3();
    x = {T.translation().x(), T.translation().y(), T.translation().z(), q.x(), q.y(), q.z(), q.w()};
    e->ext_.push_back(x);
  }
  e->timeshift_ns_ = rig.cameras[cameras.front()].timeshift_cam_imu_s * 1e9;
  return e;
}

void Estimator::AddImu(const formats::ImuSample& s) {
  imu_.push_back(s);
  // Keep what the window and the initialization can still need.
  int64_t window_start = -1;
  {
    std::lock_guard<std::mutex> l(head_mu_);
    if (head_keyframes_ > 0) window_start = head_window_start_ns_;
  }
  const int64_t keep_from = window_start < 0 ? s.t_ns - static_cast<int64_t>(2e9 * o_.init_window_s) - 1'000'000'000 : window_start - 1'000'000'000;
  while (imu_.size() > 2 && imu_[1].t_ns < keep_from) imu_.pop_front();
}

std::unique_ptr<Preintegration> Estimator::Integrate(int64_t t0, int64_t t1, const Eigen::Vector3d& bg, const Eigen::Vector3d& ba, bool mean_only) const {
  // Samples interpolated at t0 and t1.
  auto at = [&](int64_t t, Eigen::Vector3d* g, Eigen::Vector3d* a) {
    auto it = std::lower_bound(imu_.begin(), imu_.end(), t, [](const formats::ImuSample& s, int64_t x) { return s.t_ns < x; });
    if (it == imu_.end()) {
      *g = imu_.back().gyro, *a = imu_.back().accel;
    } else if (it == imu_.begin() || it->t_ns == t) {
      *g = it->gyro, *a = it->accel;
    } else {
      const auto& p = *(it - 1);
      const double s = static_cast<double>(t - p.t_ns) / static_cast<double>(it->t_ns - p.t_ns);
      *g = (1 - s) * p.gyro + s * it->gyro, *a = (1 - s) * p.accel + s * it->accel;
    }
  };
  Eigen::Vector3d g0, a0;
  at(t0, &g0, &a0);
  auto pre = std::make_unique<Preintegration>(*rig_.imu, g0, a0, bg, ba, mean_only);
  int64_t last = t0;
  for (const auto& s : imu_) {
    if (s.t_ns <= t0) continue;
    if (s.t_ns >= t1) break;
    pre->Integrate((s.t_ns - last) * 1e-9, s.gyro, s.accel);
    last = s.t_ns;
  }
  Eigen::Vector3d g1, a1;
  at(t1, &g1, &a1);
  pre->Integrate((t1 - last) * 1e-9, g1, a1);
  return pre;
}

std::optional<Eigen::Matrix3d> Estimator::RotationBetweenFrames(int64_t t0_ns, int64_t t1_ns) const {
  const int64_t shift = static_cast<int64_t>(std::llround(timeshift_ns_));
  const int64_t t0 = t0_ns + shift, t1 = t1_ns + shift;
  if (t1 < t0 || imu_.empty() || imu_.front().t_ns > t0 || imu_.back().t_ns < t1) return std::nullopt;
  Eigen::Vector3d bg = Eigen::Vector3d::Zero();
  {
    std::lock_guard<std::mutex> l(head_mu_);
    if (head_keyframes_ > 0) bg = head_.bg;
  }
  return Integrate(t0, t1, bg, Eigen::Vector3d::Zero(), /*mean_only=*/true)->gamma().toRotationMatrix();
}

NavState Estimator::StateOf(const KeyFrame& kf) const {
  NavState s;
  s.t_ns = kf.t_ns;
  s.T_world_imu = kf.T();
  s.v_world = kf.v();
  s.bg = kf.bg();
  s.ba = kf.ba();
  return s;
}

bool Estimator::Initialize(int64_t t) {
  const int64_t t0 = t - static_cast<int64_t>(o_.init_window_s * 1e9);
  if (imu_.empty() || imu_.front().t_ns > t0 || imu_.back().t_ns < t - 20'000'000) return false;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), g = Eigen::Vector3d::Zero();
  int n = 0;
  for (const auto& s : imu_) {
    if (s.t_ns < t0 || s.t_ns > t) continue;
    a += s.accel, g += s.gyro, ++n;
  }
  if (n < 5) return false;
  a /= n, g /= n;
  // At rest the accelerometer sees -gravity (up) and the gyro its bias. Moving, the mean specific
  // force still points roughly up (accelerations are small against g) but the velocity and the
  // gyro bias are unknown: loose priors, and the window (with the metric cross-camera landmarks)
  // estimates them. Yaw is free: zero.
  // (Not the IMU's spread: a drone with its rotors spinning vibrates while it stands still.)
  still_start_ = !image_moving_ && std::abs(a.norm() - gravity_.norm()) < 0.3 && g.norm() < 0.1;
  const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(a.normalized(), Eigen::Vector3d::UnitZ());
  auto kf = std::make_unique<KeyFrame>();
  kf->id = next_kf_id_++;
  kf->t_ns = t;
  kf->Set(Eigen::Vector3d::Zero(), q, Eigen::Vector3d::Zero(), still_start_ ? g : Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  // The initial prior: position and yaw fixed (the gauge), roll/pitch from gravity.
  prior_ = std::make_unique<Prior>();
  prior_->blocks = {{kf->pose, std::vector<double>(kf->pose, kf->pose + 7), &ThePoseManifold(), 7, 6},
                    {kf->sb, std::vector<double>(kf->sb, kf->sb + 9), nullptr, 9, 9}};
  Eigen::VectorXd sigma(15);
  const double sba = o_.init_accel_bias_sigma;
  if (still_start_) {
    sigma << 1e-3, 1e-3, 1e-3, 0.02, 0.02, 1e-3, 0.05, 0.05, 0.05, 0.005, 0.005, 0.005, sba, sba, sba;
  } else {
    sigma << 1e-3, 1e-3, 1e-3, 0.1, 0.1, 1e-3, 2.0, 2.0, 2.0, 0.02, 0.02, 0.02, sba, sba, sba;
  }
  prior_->J = sigma.cwiseInverse().asDiagonal();
  prior_->r0 = Eigen::VectorXd::Zero(15);
  kfs_.push_back(std::move(kf));
  initialized_ = true;
  UpdateHead();
  return true;
}

void Estimator::Reset() {
  kfs_.clear();
  landmarks_.clear();
  prior_.reset();
  initialized_ = false;
  std::lock_guard<std::mutex> l(head_mu_);
  last_kf_bearings_.clear();
}

void Estimator::UpdateHead() {
  std::lock_guard<std::mutex> l(head_mu_);
  if (o_.estimate_extrinsics) {
    for (size_t c = 0; c < ext_.size(); ++c) {
      const double* x = ext_[c].data();
      T_imu_cam_[c] = SE3(Eigen::Quaterniond(x[6], x[3], x[4], x[5]).normalized(), Eigen::Vector3d(x[0], x[1], x[2]));
    }
  }
  head_td_ = td_;
  head_initialized_ = initialized_;
  head_keyframes_ = static_cast<int>(kfs_.size());
  if (kfs_.empty()) return;
  const KeyFrame& kf = *kfs_.back();
  head_ = {kf.t_ns, kf.p(), kf.v(), kf.bg(), kf.ba(), kf.q(), window_has_cov_, window_cov_};
  ++head_version_;
  head_window_start_ns_ = kfs_.front()->t_ns;
}

bool Estimator::initialized() const {
  std::lock_guard<std::mutex> l(head_mu_);
  return head_initialized_;
}

VioCalibration Estimator::calibration() const {
  std::lock_guard<std::mutex> l(head_mu_);
  VioCalibration c;
  c.T_imu_cam = T_imu_cam_;
  c.td_s = head_td_;
  c.time_offset_s = timeshift_ns_ * 1e-9 + head_td_;
  return c;
}

std::optional<NavState> Estimator::Propagate(int64_t t_ns) const {
  Head kf;
  uint64_t version = 0;
  {
    std::lock_guard<std::mutex> l(head_mu_);
    if (head_keyframes_ == 0) return std::nullopt;
    kf = head_;
    version = head_version_;
  }
  if (imu_.empty() || t_ns < kf.t_ns) return std::nullopt;
  // Mean-only midpoint propagation (no covariance): the IMU-rate output.
  Eigen::Vector3d p = kf.p, v = kf.v;
  Eigen::Quaterniond q = kf.q;
  const Eigen::Vector3d bg = kf.bg, ba = kf.ba;
  int64_t last_t = kf.t_ns;
  Eigen::Vector3d last_g = Eigen::Vector3d::Zero(), last_a = Eigen::Vector3d::Zero();
  bool have = false;
  Eigen::Vector3d omega = Eigen::Vector3d::Zero();
  // From the sample before the keyframe on (the deque is in time order), or on from where the
  // last call for this head stopped.
  auto from = std::lower_bound(imu_.begin(), imu_.end(), kf.t_ns, [](const formats::ImuSample& s, int64_t x) { return s.t_ns < x; });
  if (from != imu_.begin()) --from;
  std::lock_guard<std::mutex> cache_lock(propagation_mu_);
  Propagation& c = propagation_;
  if (c.head_version == version && c.done_t_ns <= t_ns) {
    p = c.p, v = c.v, q = c.q, last_t = c.last_t, last_g = c.last_g, last_a = c.last_a, have = c.have, omega = c.omega;
    from = std::upper_bound(imu_.begin(), imu_.end(), c.done_t_ns, [](int64_t x, const formats::ImuSample& s) { return x < s.t_ns; });
  }
  bool stepped = false;
  int64_t done = 0;
  for (auto it = from; it != imu_.end(); ++it) {
    const formats::ImuSample& s = *it;
    if (s.t_ns < kf.t_ns) {
      last_g = s.gyro, last_a = s.accel, have = true;
      stepped = true, done = s.t_ns;
      continue;
    }
    if (s.t_ns > t_ns) break;
    if (!have) last_g = s.gyro, last_a = s.accel, have = true;
    const double dt = (s.t_ns - last_t) * 1e-9;
    const Eigen::Vector3d w = 0.5 * (last_g + s.gyro) - bg;
    const Eigen::Quaterniond q1 = (q * ExpSO3(w * dt)).normalized();
    const Eigen::Vector3d acc = 0.5 * (q * (last_a - ba) + q1 * (s.accel - ba)) + gravity_;
    p += v * dt + 0.5 * acc * dt * dt;
    v += acc * dt;
    q = q1;
    omega = s.gyro - bg;
    last_t = s.t_ns, last_g = s.gyro, last_a = s.accel;
    stepped = true, done = s.t_ns;
  }
  if (stepped) c = {version, done, last_t, p, v, last_g, last_a, omega, q, have};
  NavState st;
  st.t_ns = t_ns;
  st.T_world_imu = SE3(q, p);
  st.v_world = v;
  st.bg = bg;
  st.ba = ba;
  st.omega = omega;
  st.has_covariance = kf.has_cov;
  if (kf.has_cov) st.covariance = kf.cov;
  return st;
}

void Estimator::FinishKeyframe() {
  if (static_cast<int>(kfs_.size()) > o_.window) Marginalize();
  // Re-integrate where the bias estimate moved far from the linearization point.
  for (size_t i = 1; i < kfs_.size(); ++i) {
    Preintegration& p = *kfs_[i]->pre;
    const KeyFrame& prev = *kfs_[i - 1];
    if ((prev.bg() - p.bg()).norm() > o_.repropagate_gyro_bias || (prev.ba() - p.ba()).norm() > o_.repropagate_accel_bias) {
      p.Repropagate(prev.bg(), prev.ba());
    }
  }
}

Result<Estimator::Step> Estimator::Predict(const FrontendFrame& frame) {
  if (frame.cameras.size() != cameras_.size()) return InvalidArgumentError("frontend frame has the wrong number of cameras");
  const int64_t t = frame.t_ns + static_cast<int64_t>(std::llround(timeshift_ns_));
  Step step;
  FrameUpdate up;
  for (const auto& c : frame.cameras) up.tracked += static_cast<int>(c.size());
  if (!imu_.empty()) step.have_gyro = true, step.gyro = imu_.back().gyro;
  Head last;
  int keyframes = 0;
  bool initialized = false;
  {
    std::lock_guard<std::mutex> l(head_mu_);
    last = head_, keyframes = head_keyframes_, initialized = head_initialized_;
  }
  if (keyframes > 0 && t <= last.t_ns) return InvalidArgumentError("frame at " + std::to_string(frame.t_ns) + " ns is not after the last keyframe");
  if (!initialized) {
    // Image motion since the previous frame tells a still rig from one at constant velocity (which
    // the IMU alone cannot).
    double flow = 0;
    int common = 0;
    std::map<uint64_t, Eigen::Vector3d> bearings;
    for (const auto& c : frame.cameras) {
      for (const Feature& f : c) {
        bearings[f.id] = f.bearing;
        auto it = prev_frame_bearings_.find(f.id);
        if (it != prev_frame_bearings_.end()) flow += std::acos(std::clamp(it->second.dot(f.bearing), -1.0, 1.0)) * focal_px_, ++common;
      }
    }
    const bool had_previous = !prev_frame_bearings_.empty();
    prev_frame_bearings_ = std::move(bearings);
    image_moving_ = common > 0 && flow / common > 0.3;
    // The first frame has no image motion to look at: initialize from the second on.
    if (!had_previous || !Initialize(t)) return step;
    step.keyframe = step.first = true;
    step.update = up;
    return step;
  }
  // The prediction needs the mean only; a keyframe's factor gets the full integration (AddKeyframe).
  const auto t_pre = std::chrono::steady_clock::now();
  step.pre = Integrate(last.t_ns, t, last.bg, last.ba, /*mean_only=*/true);
  up.preintegration_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_pre).count();
  Eigen::Vector3d& p = step.p;
  Eigen::Vector3d& v = step.v;
  Eigen::Quaterniond& q = step.q;
  step.pre->Predict(last.p, last.q, last.v, gravity_, &p, &q, &v);
  up.state.t_ns = t;
  up.state.T_world_imu = SE3(q, p);
  up.state.v_world = v;
  up.state.bg = last.bg;
  up.state.ba = last.ba;
  up.state.has_covariance = last.has_cov;
  if (last.has_cov) up.state.covariance = last.cov;
  // Keyframe decision: rotation-compensated parallax and survival of the last keyframe's features.
  const Eigen::Matrix3d R_j_i = q.toRotationMatrix().transpose() * last.q.toRotationMatrix();
  double parallax = 0;
  int common = 0;
  size_t reference = 0;
  {
    std::lock_guard<std::mutex> l(head_mu_);
    reference = last_kf_bearings_.size();
    for (size_t k = 0; k < frame.cameras.size(); ++k) {
      const Eigen::Matrix3d R = T_imu_cam_[k].rotation().transpose() * R_j_i * T_imu_cam_[k].rotation();
      for (const Feature& f : frame.cameras[k]) {
        auto it = last_kf_bearings_.find(f.id);
        if (it == last_kf_bearings_.end()) continue;
        parallax += std::acos(std::clamp((R * it->second).dot(f.bearing), -1.0, 1.0)) * focal_px_;
        ++common;
      }
    }
  }
  if (common) parallax /= common;
  const double ratio = reference == 0 ? 0 : static_cast<double>(common) / reference;
  step.keyframe =
      keyframes < 2 || parallax > o_.keyframe_parallax_px || ratio < o_.keyframe_track_ratio || (t - last.t_ns) * 1e-9 >= o_.keyframe_max_interval_s;
  if (!step.keyframe && step.have_gyro) up.state.omega = step.gyro - up.state.bg;
  up.keyframe = step.keyframe;
  step.update = up;
  return step;
}

void Estimator::AddKeyframe(Step* step) {
  if (step->first) return;  // The initialization put it in the window.
  FrameUpdate& up = *step->update;
  const KeyFrame& last = *kfs_.back();
  const auto t_full = std::chrono::steady_clock::now();
  if (last.imu_incomplete && kfs_.size() > 1 && !imu_.empty() && imu_.back().t_ns >= last.t_ns) {
    const KeyFrame& before = *kfs_[kfs_.size() - 2];
    kfs_.back()->pre = Integrate(before.t_ns, last.t_ns, last.pre->bg(), last.pre->ba());
    kfs_.back()->imu_incomplete = false;
  }
  step->pre = Integrate(last.t_ns, up.state.t_ns, last.bg(), last.ba());  // With covariance and bias Jacobians: the factor's.
  up.preintegration_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_full).count();
  auto kf = std::make_unique<KeyFrame>();
  kf->id = next_kf_id_++;
  kf->t_ns = up.state.t_ns;
  kf->Set(step->p, step->q, step->v, last.bg(), last.ba());
  kf->pre = std::move(step->pre);
  kf->imu_incomplete = imu_.empty() || imu_.back().t_ns < kf->t_ns;
  kfs_.push_back(std::move(kf));
  UpdateHead();
}

void Estimator::Observe(const FrontendFrame& frame) {
  KeyFrame& kf = *kfs_.back();
  {
    std::lock_guard<std::mutex> l(head_mu_);
    last_kf_bearings_.clear();
    for (const auto& c : frame.cameras) {
      for (const Feature& f : c) last_kf_bearings_[f.id] = f.bearing;
    }
  }
  std::map<uint64_t, Eigen::Vector3d> velocity;  // Of this frame's features (cross observations' source).
  for (size_t k = 0; k < frame.cameras.size(); ++k) {
    for (const Feature& f : frame.cameras[k]) {
      if (o_.estimate_time_offset) velocity[f.id] = f.velocity;
      auto it = landmarks_.find(f.id);
      if (it == landmarks_.end()) {
        Landmark l;
        l.id = f.id;
        l.cam = static_cast<int>(k);
        l.anchor_kf = kf.id;
        l.b_anchor = f.bearing;
        l.v_anchor = f.velocity;
        l.rho = 1.0 / 4.0;
        landmarks_.emplace(f.id, l);
      } else {
        it->second.obs[{kf.id, static_cast<int>(k)}] = {f.bearing, f.velocity};
      }
    }
  }
  for (const CrossObservation& x : frame.cross) {
    auto it = landmarks_.find(x.id);
    if (it == landmarks_.end() || (it->second.anchor_kf == kf.id && it->second.cam == x.to)) continue;
    // A cross match's image velocity: its source's, rotated into the other camera (exact for the
    // rotation, which dominates image motion; the translation's part differs by the parallax).
    // Without it (zero) the offset was not found: 0.9 ms for 10 ms on a random flight.
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    auto vel = velocity.find(x.id);
    if (vel != velocity.end()) v = T_imu_cam_[x.to].rotation().transpose() * (T_imu_cam_[x.from].rotation() * vel->second);
    it->second.obs[{kf.id, x.to}] = {x.bearing, v};
  }
}

FrameUpdate Estimator::Optimize(Step step) {
  FrameUpdate up = *step.update;
  up.keyframe = true;
  const int64_t t = kfs_.back()->t_ns;
  if (kfs_.size() > 1) {
    Solve(&up);
    RemoveOutliers();
  }
  const std::string failure = CheckFailure(up.tracked);
  if (!failure.empty()) {
    // Start again from this frame, from the last propagated state (attitude, velocity) rather
    // than from rest: logs need not stop for it.
    const KeyFrame& bad = *kfs_.back();
    const NavState keep = up.state.t_ns ? up.state : StateOf(bad);
    Reset();
    window_has_cov_ = false;
    auto nkf = std::make_unique<KeyFrame>();
    nkf->id = next_kf_id_++;
    nkf->t_ns = t;
    const Eigen::Vector3d bg = keep.bg.norm() < o_.max_gyro_bias ? keep.bg : Eigen::Vector3d::Zero();
    nkf->Set(keep.T_world_imu.translation(), keep.T_world_imu.so3(), keep.v_world.norm() < o_.max_speed_mps ? keep.v_world : Eigen::Vector3d::Zero(), bg,
             Eigen::Vector3d::Zero());
    prior_ = std::make_unique<Prior>();
    prior_->blocks = {{nkf->pose, std::vector<double>(nkf->pose, nkf->pose + 7), &ThePoseManifold(), 7, 6},
                      {nkf->sb, std::vector<double>(nkf->sb, nkf->sb + 9), nullptr, 9, 9}};
    Eigen::VectorXd sigma(15);
    sigma << 0.01, 0.01, 0.01, 0.05, 0.05, 0.01, 0.5, 0.5, 0.5, 0.01, 0.01, 0.01, 0.2, 0.2, 0.2;
    prior_->J = sigma.cwiseInverse().asDiagonal();
    prior_->r0 = Eigen::VectorXd::Zero(15);
    kfs_.push_back(std::move(nkf));
    initialized_ = true;
    up.reinitialized = true;
    up.failure = failure;
  }
  FinishKeyframe();
  UpdateHead();
  up.state = StateOf(*kfs_.back());
  up.state.has_covariance = window_has_cov_;
  if (window_has_cov_) up.state.covariance = window_cov_;
  if (step.have_gyro) up.state.omega = step.gyro - up.state.bg;
  return up;
}

std::string Estimator::CheckFailure(int tracked) const {
  const KeyFrame& kf = *kfs_.back();
  if (!std::isfinite(kf.p().norm()) || !std::isfinite(kf.v().norm())) return "the state is not finite";
  if (kf.v().norm() > o_.max_speed_mps) return "speed " + std::to_string(kf.v().norm()) + " m/s beyond the limit";
  if (kf.bg().norm() > o_.max_gyro_bias) return "gyro bias " + std::to_string(kf.bg().norm()) + " rad/s beyond the limit";
  if (kf.ba().norm() > o_.max_accel_bias) return "accelerometer bias " + std::to_string(kf.ba().norm()) + " m/s^2 beyond the limit";
  if (kfs_.size() > 2 && tracked < o_.min_tracked) return "only " + std::to_string(tracked) + " tracked features";
  return "";
}

void Estimator::Landmarks(std::vector<Eigen::Vector3f>* points, std::vector<float>* cameras) const {
  std::map<int64_t, const KeyFrame*> by_id;
  for (const auto& kf : kfs_) by_id[kf->id] = kf.get();
  for (const auto& [id, l] : landmarks_) {
    auto a = by_id.find(l.anchor_kf);
    if (a == by_id.end() || l.obs.empty() || !l.triangulated) continue;
    points->push_back((a->second->T() * (T_imu_cam_[l.cam] * (l.b_anchor / l.rho))).cast<float>());
    cameras->push_back(static_cast<float>(cameras_[l.cam]));
  }
}
}  // namespace omni::vio
