#include "omni/calibration/imu_calibration.h"

#include <ceres/ceres.h>
#include <fmt/format.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>

#include "omni/calibration/intrinsics.h"
#include "reprojection.h"

namespace omni::calibration {
namespace {

using internal::FromBlock;
using internal::ToBlock;
using internal::WithMath;
template <typename T>
using Vec3 = Eigen::Matrix<T, 3, 1>;

// Rotation vector <-> unit quaternion, for Ceres Jets too (first order below 1e-6 rad).
template <typename T>
Eigen::Quaternion<T> ExpQ(const Vec3<T>& phi) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T t2 = phi.squaredNorm();
  if (t2 < T(1e-12)) return Eigen::Quaternion<T>(T(1), phi.x() / T(2), phi.y() / T(2), phi.z() / T(2)).normalized();
  const T theta = sqrt(t2);
  const T s = sin(theta / T(2)) / theta;
  return Eigen::Quaternion<T>(cos(theta / T(2)), s * phi.x(), s * phi.y(), s * phi.z());
}
template <typename T>
Vec3<T> LogQ(Eigen::Quaternion<T> q) {
  using std::atan2;
  using std::sqrt;
  if (q.w() < T(0)) q.coeffs() = -q.coeffs();
  const T v2 = q.vec().squaredNorm();
  if (v2 < T(1e-12)) return q.vec() * (T(2) / q.w());
  const T v = sqrt(v2);
  return q.vec() * (T(2) * atan2(v, q.w()) / v);
}

// A uniform cubic B-spline of the IMU's pose in the target frame over IMU time: control point i
// at t0 + (i - 1) dt; segment s = [t0 + s dt, t0 + (s + 1) dt) uses control points s .. s + 3.
struct SplineLayout {
  double t0 = 0, dt = 0.05;
  int count = 0;
  // The segment of time t and the position u in it (clamped to the valid range).
  int Segment(double t) const { return std::clamp(static_cast<int>(std::floor((t - t0) / dt)), 0, count - 4); }
  double end() const { return t0 + (count - 3) * dt; }
};

// Rotation R(u) = q0 A1 A2 A3 (cumulative basis, Sommer et al. 2020) and the body angular
// velocity omega = b3' d3 + A3^T (b2' d2 + A2^T b1' d1), with d_j = Log(q_{j-1}^-1 q_j).
template <typename T, typename U>
void SplineRotation(const T* const* q, const U& u, double inv_dt, Eigen::Quaternion<T>* R, Vec3<T>* omega) {
  const U u2 = u * u, u3 = u2 * u;
  const U b[3] = {(U(5) + U(3) * u - U(3) * u2 + u3) / U(6), (U(1) + U(3) * u + U(3) * u2 - U(2) * u3) / U(6), u3 / U(6)};
  const U db[3] = {(U(3) - U(6) * u + U(3) * u2) / U(6), (U(3) + U(6) * u - U(6) * u2) / U(6), U(3) * u2 / U(6)};
  Eigen::Quaternion<T> Q[4];
  for (int i = 0; i < 4; ++i) Q[i] = Eigen::Quaternion<T>(q[i][3], q[i][0], q[i][1], q[i][2]);
  Vec3<T> d[3];
  Eigen::Quaternion<T> A[3];
  *R = Q[0];
  for (int j = 0; j < 3; ++j) {
    d[j] = LogQ<T>(Q[j].conjugate() * Q[j + 1]);
    A[j] = ExpQ<T>(Vec3<T>(d[j] * T(b[j])));
    *R = *R * A[j];
  }
  if (omega) {
    Vec3<T> w = d[0] * T(db[0] * inv_dt);
    w = A[1].conjugate() * w + d[1] * T(db[1] * inv_dt);
    w = A[2].conjugate() * w + d[2] * T(db[2] * inv_dt);
    *omega = w;
  }
}

// Position p(u) and its second derivative (per second squared).
template <typename T, typename U>
void SplinePosition(const T* const* p, const U& u, double inv_dt, Vec3<T>* pos, Vec3<T>* acc) {
  const U w[4] = {(U(1) - u) * (U(1) - u) * (U(1) - u) / U(6), (U(3) * u * u * u - U(6) * u * u + U(4)) / U(6),
                  (U(-3) * u * u * u + U(3) * u * u + U(3) * u + U(1)) / U(6), u * u * u / U(6)};
  const U a[4] = {U(1) - u, U(3) * u - U(2), U(-3) * u + U(1), u};
  if (pos) pos->setZero();
  if (acc) acc->setZero();
  for (int i = 0; i < 4; ++i) {
    const Eigen::Map<const Vec3<T>> P(p[i]);
    if (pos) *pos += P * T(w[i]);
    if (acc) *acc += P * T(a[i] * inv_dt * inv_dt);
  }
}

struct GyroCost {
  GyroCost(double u, double inv_dt, const Eigen::Vector3d& w, double sigma) : u_(u), inv_dt_(inv_dt), w_(w), s_(1.0 / sigma) {}
  template <typename T>
  bool operator()(const T* q0, const T* q1, const T* q2, const T* q3, const T* bg, T* r) const {
    const T* q[4] = {q0, q1, q2, q3};
    Eigen::Quaternion<T> R;
    Vec3<T> omega;
    SplineRotation(q, u_, inv_dt_, &R, &omega);
    for (int i = 0; i < 3; ++i) r[i] = (omega[i] + bg[i] - T(w_[i])) * T(s_);
    return true;
  }
  double u_, inv_dt_;
  Eigen::Vector3d w_;
  double s_;
};

struct AccelCost {
  AccelCost(double u, double inv_dt, const Eigen::Vector3d& a, double sigma) : u_(u), inv_dt_(inv_dt), a_(a), s_(1.0 / sigma) {}
  template <typename T>
  bool operator()(const T* q0, const T* q1, const T* q2, const T* q3, const T* p0, const T* p1, const T* p2, const T* p3, const T* g, const T* ba, T* r) const {
    const T* q[4] = {q0, q1, q2, q3};
    const T* p[4] = {p0, p1, p2, p3};
    Eigen::Quaternion<T> R;
    SplineRotation(q, u_, inv_dt_, &R, static_cast<Vec3<T>*>(nullptr));
    Vec3<T> acc;
    SplinePosition(p, u_, inv_dt_, static_cast<Vec3<T>*>(nullptr), &acc);
    const Vec3<T> f = R.conjugate() * (acc - Eigen::Map<const Vec3<T>>(g));
    for (int i = 0; i < 3; ++i) r[i] = (f[i] + ba[i] - T(a_[i])) * T(s_);
    return true;
  }
  double u_, inv_dt_;
  Eigen::Vector3d a_;
  double s_;
};

// A target corner seen by camera e at camera time t_cam (IMU time t_cam + d): the spline's IMU
// pose, then camera 0 from the IMU, then camera e from camera 0.
template <typename Math>
struct SplineCornerCost {
  SplineCornerCost(const SplineLayout& l, int segment, double t_cam, const Eigen::VectorXd& k, const SE3& T_e_c0, const Eigen::Vector3d& P,
                   const Eigen::Vector2d& uv, double sigma_px)
      : l_(l), segment_(segment), t_(t_cam), k_(k), T_e_c0_(T_e_c0), P_(P), uv_(uv), s_(1.0 / sigma_px) {}
  template <typename T>
  bool operator()(const T* q0, const T* q1, const T* q2, const T* q3, const T* p0, const T* p1, const T* p2, const T* p3, const T* ext, const T* d,
                  T* r) const {
    const T* q[4] = {q0, q1, q2, q3};
    const T* p[4] = {p0, p1, p2, p3};
    const T u = (T(t_) + d[0] - T(l_.t0)) / T(l_.dt) - T(static_cast<double>(segment_));
    Eigen::Quaternion<T> R;
    SplineRotation(q, u, 1.0 / l_.dt, &R, static_cast<Vec3<T>*>(nullptr));
    Vec3<T> pos;
    SplinePosition(p, u, 1.0 / l_.dt, &pos, static_cast<Vec3<T>*>(nullptr));
    const Vec3<T> x_imu = R.conjugate() * (P_.cast<T>() - pos);
    const Eigen::Quaternion<T> q_c0_imu(ext[6], ext[3], ext[4], ext[5]);
    const Vec3<T> x_c0 = q_c0_imu * x_imu + Eigen::Map<const Vec3<T>>(ext);
    const Vec3<T> x_e = T_e_c0_.rotation().cast<T>() * x_c0 + T_e_c0_.translation().cast<T>();
    T k[Math::kNumParams];
    for (int i = 0; i < Math::kNumParams; ++i) k[i] = T(k_[i]);
    Eigen::Matrix<T, 2, 1> uv;
    if (!Math::Project(k, camera_math::DomainLimits{}, x_e, &uv, static_cast<Eigen::Matrix<T, 2, 3>*>(nullptr),
                       static_cast<Eigen::Matrix<T, 2, Math::kNumParams>*>(nullptr))) {
      return false;
    }
    r[0] = (uv.x() - T(uv_.x())) * T(s_);
    r[1] = (uv.y() - T(uv_.y())) * T(s_);
    return true;
  }
  SplineLayout l_;
  int segment_;
  double t_;
  Eigen::VectorXd k_;
  SE3 T_e_c0_;
  Eigen::Vector3d P_;
  Eigen::Vector2d uv_;
  double s_;  // 1 / sigma (px).
};

// Linear interpolation of a sampled signal at t (false outside it).
bool Interp(const std::vector<double>& t, const std::vector<double>& v, double x, double* out) {
  if (t.empty() || x < t.front() || x > t.back()) return false;
  const size_t i = std::upper_bound(t.begin(), t.end(), x) - t.begin();
  if (i == 0) return *out = v.front(), true;
  if (i >= t.size()) return *out = v.back(), true;
  const double s = (x - t[i - 1]) / (t[i] - t[i - 1]);
  *out = (1 - s) * v[i - 1] + s * v[i];
  return true;
}

// 1. The rig's motion: camera 0's pose in the target frame per frame set (camera time), from the
// camera that sees the most corners.
struct RigMotion {
  std::vector<double> t;  // s
  std::vector<SE3> T_target_c0;
  // Interpolated between the two poses around t_cam (clamped to the first and last).
  SE3 At(double t_cam) const {
    const size_t i = std::clamp<size_t>(std::upper_bound(t.begin(), t.end(), t_cam) - t.begin(), 1, t.size() - 1);
    const double s = std::clamp((t_cam - t[i - 1]) / (t[i] - t[i - 1]), 0.0, 1.0);
    return Interpolate(T_target_c0[i - 1], T_target_c0[i], s);
  }
};

Result<RigMotion> RigMotionFromTarget(const CalibrationTarget& target, const RecordingDetections& det, const std::vector<const CameraModel*>& models,
                                      const std::vector<SE3>& T_cam_cam0) {
  const size_t E = det.cameras.size();
  RigMotion m;
  for (size_t f = 0; f < det.t_ns.size(); ++f) {
    size_t best = E;
    for (size_t e = 0; e < E; ++e) {
      if (det.views[e][f].ids.size() >= kMinPoseCorners && (best == E || det.views[e][f].ids.size() > det.views[best][f].ids.size())) best = e;
    }
    if (best == E) continue;
    double rms = 0;
    Result<SE3> T = EstimateTargetPose(target, det.views[best][f], *models[best], &rms);
    if (!T.ok() || rms > 2.0) continue;
    m.t.push_back(det.t_ns[f] * 1e-9);
    m.T_target_c0.push_back((T_cam_cam0[best].Inverse() * *T).Inverse());
  }
  if (m.t.size() < 20) return FailedPreconditionError(fmt::format("the target's pose is known in {} frame sets: at least 20 are needed", m.t.size()));
  return m;
}

// 2. Angular velocities: the cameras' between consecutive poses (in camera 0, at the interval's
// middle), and the gyroscope's speeds.
struct AngularSpeeds {
  std::vector<double> t, norm;
  std::vector<Eigen::Vector3d> w;
  std::vector<double> dt;  // The cameras': the interval each velocity is the mean over.
};

// The median spacing of the detections' frame sets (s): 0.05 for a 20 Hz recording.
double FrameInterval(const RecordingDetections& det) {
  std::vector<double> d;
  for (size_t f = 1; f < det.t_ns.size(); ++f) d.push_back((det.t_ns[f] - det.t_ns[f - 1]) * 1e-9);
  return Median(std::move(d), 0.05);
}

// Between poses at most 2.2 frame intervals apart (a pose or two missing is fine; a long gap
// would alias the rotation).
AngularSpeeds CameraAngularVelocities(const RigMotion& m, double frame_interval_s) {
  AngularSpeeds a;
  for (size_t i = 0; i + 1 < m.t.size(); ++i) {
    const double dt = m.t[i + 1] - m.t[i];
    if (dt <= 0 || dt > 2.2 * frame_interval_s) continue;
    const Eigen::Vector3d w = LogQ<double>(m.T_target_c0[i].so3().conjugate() * m.T_target_c0[i + 1].so3()) / dt;
    a.t.push_back(0.5 * (m.t[i] + m.t[i + 1]));
    a.w.push_back(w);
    a.norm.push_back(w.norm());
    a.dt.push_back(dt);
  }
  return a;
}

AngularSpeeds GyroSpeeds(const std::vector<formats::ImuSample>& imu) {
  AngularSpeeds a;
  for (const formats::ImuSample& s : imu) {
    a.t.push_back(s.t_ns * 1e-9);
    a.norm.push_back(s.gyro.norm());
  }
  return a;
}

// The correlation of the cameras' angular speeds with the gyroscope's moved by tau (-1 where
// fewer than 11 pairs overlap).
double SpeedCorrelation(const AngularSpeeds& cams, const AngularSpeeds& gyro, double tau) {
  std::vector<double> a, b;
  for (size_t i = 0; i < cams.t.size(); ++i) {
    double g;
    if (Interp(gyro.t, gyro.norm, cams.t[i] + tau, &g)) a.push_back(cams.norm[i]), b.push_back(g);
  }
  if (a.size() <= 10) return -1;
  const double ma = std::accumulate(a.begin(), a.end(), 0.0) / a.size(), mb = std::accumulate(b.begin(), b.end(), 0.0) / b.size();
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size(); ++i) sab += (a[i] - ma) * (b[i] - mb), saa += (a[i] - ma) * (a[i] - ma), sbb += (b[i] - mb) * (b[i] - mb);
  return sab / std::sqrt(std::max(1e-18, saa * sbb));
}

// The time offset: the best correlation on a 0.5 ms grid within +-max_offset_s, refined by the
// parabola through the peak and its neighbours.
Result<double> CrossCorrelateTimeOffset(const AngularSpeeds& cams, const AngularSpeeds& gyro, double max_offset_s) {
  double best_tau = 0, best_score = -std::numeric_limits<double>::infinity();
  std::vector<double> scores;
  const double step = 0.0005;
  for (double tau = -max_offset_s; tau <= max_offset_s + 1e-12; tau += step) {
    const double score = SpeedCorrelation(cams, gyro, tau);
    scores.push_back(score);
    if (score > best_score) best_score = score, best_tau = tau;
  }
  const size_t i = static_cast<size_t>(std::lround((best_tau + max_offset_s) / step));
  if (i > 0 && i + 1 < scores.size()) {
    const double den = scores[i - 1] - 2 * scores[i] + scores[i + 1];
    if (den < 0) best_tau += 0.5 * step * (scores[i - 1] - scores[i + 1]) / den;
  }
  if (!(best_score > 0.5)) {
    return FailedPreconditionError(
        fmt::format("the cameras' and the gyroscope's angular speeds do not correlate (best {:.2f} within +-{} s): is the IMU's clock the cameras', and does "
                    "the recording rotate the rig?",
                    best_score, max_offset_s));
  }
  return best_tau;
}

// 3. The rotation camera 0 <- IMU: Horn / Kabsch on the cameras' angular velocities paired with
// the gyroscope's averaged over the same interval.
Eigen::Quaterniond CameraImuRotation(const AngularSpeeds& cams, const AngularSpeeds& gyro, const std::vector<formats::ImuSample>& imu, double tau) {
  const std::vector<double>& gi_t = gyro.t;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < cams.t.size(); ++i) {
    const double t = cams.t[i] + tau;
    const size_t j = std::lower_bound(gi_t.begin(), gi_t.end(), t) - gi_t.begin();
    if (j == 0 || j >= imu.size()) continue;
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    int n = 0;
    const double half = 0.5 * cams.dt[i];
    for (size_t k = j; k > 0 && gi_t[k] > t - half; --k) g += imu[k].gyro, ++n;
    for (size_t k = j + 1; k < imu.size() && gi_t[k] < t + half; ++k) g += imu[k].gyro, ++n;
    if (n == 0) continue;
    H += cams.w[i] * (g / n).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return Eigen::Quaterniond(Eigen::Matrix3d(svd.matrixU() * D * svd.matrixV().transpose()));
}

// 4.-5. The joint estimate over a spline of the IMU's pose: its parameters, its residual blocks
// kept per kind, its solve.
class ImuSplineProblem {
 public:
  ImuSplineProblem(const SplineLayout& layout, const Eigen::Quaterniond& q_c0_imu, double tau)
      : layout_(layout), T_c0_imu0_(q_c0_imu, Eigen::Vector3d::Zero()), store_(kKnots + 7 * static_cast<size_t>(layout.count), 0.0) {
    const std::array<double, 7> ext = ToBlock(T_c0_imu0_);
    std::copy(ext.begin(), ext.end(), Ext());
    D()[0] = tau;
    G()[2] = -9.81;
    ceres::Problem::Options po;
    po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.loss_function_ownership = ceres::TAKE_OWNERSHIP;
    po.enable_fast_removal = true;  // The outlier pass removes blocks.
    problem_ = std::make_unique<ceres::Problem>(po);
  }

  // 4. The spline from the cameras' poses moved by the offset, and gravity in the target frame:
  // minus the mean specific force turned into it (a hand-held motion's mean acceleration is
  // about zero), 9.81 long.
  void Initialise(const RigMotion& motion, const std::vector<formats::ImuSample>& imu) {
    const double tau = D()[0];
    Eigen::Quaterniond prev = Eigen::Quaterniond::Identity();
    for (int i = 0; i < layout_.count; ++i) {
      const double t_imu = layout_.t0 + (i - 1) * layout_.dt;
      const SE3 T = motion.At(t_imu - tau) * T_c0_imu0_;
      Eigen::Quaterniond q = T.so3();
      if (i > 0 && q.coeffs().dot(prev.coeffs()) < 0) q.coeffs() = -q.coeffs();  // A continuous sign for the logs.
      prev = q;
      std::copy(q.coeffs().data(), q.coeffs().data() + 4, Q(i));  // x, y, z, w.
      const Eigen::Vector3d& t = T.translation();
      std::copy(t.data(), t.data() + 3, P(i));
    }
    Eigen::Vector3d g_sum = Eigen::Vector3d::Zero();
    for (const formats::ImuSample& s : imu) {
      const double t = s.t_ns * 1e-9;
      if (t < layout_.t0 || t >= layout_.end()) continue;
      g_sum -= (motion.At(t - tau) * T_c0_imu0_).so3() * s.accel;
    }
    if (g_sum.norm() > 0) {
      const Eigen::Vector3d gn = 9.81 * g_sum.normalized();
      std::copy(gn.data(), gn.data() + 3, G());
    }
    for (int i = 0; i < layout_.count; ++i) {
      problem_->AddParameterBlock(Q(i), 4, &qman_);
      problem_->AddParameterBlock(P(i), 3);
    }
    problem_->AddParameterBlock(Ext(), 7, &pose_man_);
    problem_->AddParameterBlock(G(), 3, &sphere_);
  }

  // Every gyroscope and accelerometer sample inside the spline, weighted by the discrete noise
  // (density x sqrt(rate)).
  int AddImuResiduals(const std::vector<formats::ImuSample>& imu, double sigma_gyro, double sigma_accel) {
    sg_ = sigma_gyro;
    sa_ = sigma_accel;
    const double inv_dt = 1.0 / layout_.dt;
    int used = 0;
    for (const formats::ImuSample& s : imu) {
      const double t = s.t_ns * 1e-9;
      if (t < layout_.t0 || t >= layout_.end()) continue;
      const int seg = layout_.Segment(t);
      const double u = (t - layout_.t0) * inv_dt - seg;
      gyro_.push_back(problem_->AddResidualBlock(new ceres::AutoDiffCostFunction<GyroCost, 3, 4, 4, 4, 4, 3>(new GyroCost(u, inv_dt, s.gyro, sg_)), nullptr,
                                                 Q(seg), Q(seg + 1), Q(seg + 2), Q(seg + 3), Bg()));
      accel_.push_back(
          problem_->AddResidualBlock(new ceres::AutoDiffCostFunction<AccelCost, 3, 4, 4, 4, 4, 3, 3, 3, 3, 3, 3>(new AccelCost(u, inv_dt, s.accel, sa_)),
                                     nullptr, Q(seg), Q(seg + 1), Q(seg + 2), Q(seg + 3), P(seg), P(seg + 1), P(seg + 2), P(seg + 3), G(), Ba()));
      ++used;
    }
    return used;
  }

  // Frame sets at camera_rate_hz, at most kMaxCorners corners per view (spread over its list),
  // only corners that project at the start. Returns the frame sets used.
  // (Tested: 24, 48 and 96 corners give the same extrinsics to 0.1 mm; the IMU decides the lever arm.)
  Result<int> AddCornerResiduals(const CalibrationTarget& target, const RecordingDetections& det, const std::vector<const CameraModel*>& models,
                                 const std::vector<SE3>& T_cam_cam0, const RigMotion& motion, double camera_rate_hz, const ImuCalibrationOptions& o) {
    constexpr size_t kMaxCorners = 48;
    // The spline's first poses are interpolated between target poses: a wide gate at the start.
    constexpr double kStartGatePx = 50.0;
    corner_sigma_ = o.corner_sigma_px;
    const double tau = D()[0];
    int frames_used = 0;
    double last_t = -1e9;
    const double margin = o.max_time_offset_s + layout_.dt;
    for (size_t f = 0; f < det.t_ns.size(); ++f) {
      const double t_cam = det.t_ns[f] * 1e-9;
      if (t_cam - last_t < 1.0 / camera_rate_hz - 1e-6) continue;
      if (t_cam + tau < layout_.t0 + margin || t_cam + tau >= layout_.end() - margin) continue;
      bool any = false;
      const int seg = layout_.Segment(t_cam + tau);
      for (size_t e = 0; e < det.cameras.size(); ++e) {
        const TargetObservation& v = det.views[e][f];
        if (v.ids.size() < kMinPoseCorners) continue;
        OMNI_RETURN_IF_ERROR(WithMath(models[e]->type(), [&](auto math) -> Status {
          using Math = decltype(math);
          const size_t n = std::min<size_t>(kMaxCorners, v.ids.size());
          const SE3 T_e_target = T_cam_cam0[e] * T_c0_imu0_ * (motion.At(t_cam) * T_c0_imu0_).Inverse();
          for (size_t jj = 0; jj < n; ++jj) {
            const size_t j = jj * v.ids.size() / n;
            if (!internal::ProjectsWithMargin<Math>(models[e]->params().data(), T_e_target * target.Point(v.ids[j]), 0.05)) continue;
            any |= AddCorner(new ceres::AutoDiffCostFunction<SplineCornerCost<Math>, 2, 4, 4, 4, 4, 3, 3, 3, 3, 7, 1>(new SplineCornerCost<Math>(
                                 layout_, seg, t_cam, models[e]->params(), T_cam_cam0[e], target.Point(v.ids[j]), v.corners[j], o.corner_sigma_px)),
                             seg, o.huber_px / o.corner_sigma_px, kStartGatePx / o.corner_sigma_px);
          }
          return Status::Ok();
        }));
      }
      if (any) ++frames_used, last_t = t_cam;
    }
    return frames_used;
  }

  Status Solve(const ImuCalibrationOptions& o) {
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.max_num_iterations = o.max_iterations;
    so.num_threads = o.threads;
    so.max_num_consecutive_invalid_steps = 60;
    so.function_tolerance = 1e-12;
    so.parameter_tolerance = 1e-14;
    ceres::Solver::Summary summary;
    ceres::Solve(so, problem_.get(), &summary);
    if (!summary.IsSolutionUsable()) return InternalError("camera-IMU estimate failed: " + summary.message);
    return Status::Ok();
  }

  // The lengths of one kind's residuals in their unit (the IMU's are weighted by 1 / sigma).
  std::vector<double> Lengths(const std::vector<ceres::ResidualBlockId>& ids, int dims, double unit) const {
    std::vector<double> out;
    for (ceres::ResidualBlockId id : ids) {
      double r[3];
      problem_->EvaluateResidualBlock(id, false, nullptr, r, nullptr);
      double n2 = 0;
      for (int i = 0; i < dims; ++i) n2 += r[i] * r[i];
      out.push_back(std::sqrt(n2) * unit);
    }
    return out;
  }

  // Each kind's errors now, in its unit.
  ImuCalibrationResult::Errors Errors() const {
    return {ErrorStatsOf(Lengths(corners_, 2, corner_sigma_)), ErrorStatsOf(Lengths(gyro_, 3, sg_)), ErrorStatsOf(Lengths(accel_, 3, sa_))};
  }

  // The corners farther off than OutlierCornerLimit left out; the count.
  int LeaveOutOutliers(double min_px) {
    const std::vector<double> errors = Lengths(corners_, 2, corner_sigma_);
    const double limit = OutlierCornerLimit(errors, min_px);
    std::vector<ceres::ResidualBlockId> kept;
    for (size_t i = 0; i < corners_.size(); ++i) {
      if (errors[i] > limit) {
        problem_->RemoveResidualBlock(corners_[i]);
      } else {
        kept.push_back(corners_[i]);
      }
    }
    const int n = static_cast<int>(corners_.size() - kept.size());
    corners_ = std::move(kept);
    return n;
  }

  void HoldTimeOffset() {
    if (problem_->HasParameterBlock(D())) problem_->SetParameterBlockConstant(D());
  }

  // Standard deviations of T_cam0_imu (translation m, rotation deg: the tangent's delta is half
  // the angle) and of the offset from the covariance at the solution; false where Ceres finds the
  // problem rank-deficient.
  bool Covariance(int threads, bool offset_estimated, ImuCalibrationResult* r) {
    ceres::Covariance::Options co;
    co.num_threads = threads;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {{Ext(), Ext()}};
    if (offset_estimated) blocks.emplace_back(D(), D());
    if (!cov.Compute(blocks, problem_.get())) return false;
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> C;
    if (!cov.GetCovarianceBlockInTangentSpace(Ext(), Ext(), C.data())) return false;
    for (int i = 0; i < 3; ++i) {
      r->translation_std_m[i] = std::sqrt(std::max(0.0, C(i, i)));
      r->rotation_std_deg[i] = 2 * std::sqrt(std::max(0.0, C(3 + i, 3 + i))) * 180 / M_PI;
    }
    if (offset_estimated) {
      double var = 0;
      if (!cov.GetCovarianceBlock(D(), D(), &var)) return false;
      r->time_offset_std_s = std::sqrt(std::max(0.0, var));
    }
    return true;
  }

  SE3 T_cam0_imu() const { return FromBlock(&store_[kExt]); }
  double time_offset_s() const { return store_[kD]; }
  Eigen::Vector3d gravity() const { return Eigen::Map<const Eigen::Vector3d>(&store_[kG]); }
  Eigen::Vector3d gyro_bias() const { return Eigen::Map<const Eigen::Vector3d>(&store_[kBg]); }
  Eigen::Vector3d accel_bias() const { return Eigen::Map<const Eigen::Vector3d>(&store_[kBa]); }

 private:
  // Adds a corner's cost if it evaluates within `gate` (residual units) at the start (else deletes it).
  bool AddCorner(ceres::CostFunction* cost, int seg, double huber, double gate) {
    double r[2];
    const double* params[] = {Q(seg), Q(seg + 1), Q(seg + 2), Q(seg + 3), P(seg), P(seg + 1), P(seg + 2), P(seg + 3), Ext(), D()};
    if (!cost->Evaluate(params, r, nullptr) || std::hypot(r[0], r[1]) > gate) {
      delete cost;
      return false;
    }
    corners_.push_back(problem_->AddResidualBlock(cost, new ceres::HuberLoss(huber), Q(seg), Q(seg + 1), Q(seg + 2), Q(seg + 3), P(seg), P(seg + 1), P(seg + 2),
                                                  P(seg + 3), Ext(), D()));
    return true;
  }

  SplineLayout layout_;
  SE3 T_c0_imu0_;
  // Every parameter block in one buffer, in a fixed layout: T_cam0_imu, the offset, gravity, the
  // biases, then per control point its rotation (x, y, z, w) and position. Ceres' covariance orders
  // the blocks by their addresses: in one buffer that order is the layout's, the same every run
  // (blocks allocated one by one would order by the heap's history).
  static constexpr size_t kExt = 0, kD = 7, kG = 8, kBg = 11, kBa = 14, kKnots = 17;
  std::vector<double> store_;
  double* Ext() { return &store_[kExt]; }
  double* D() { return &store_[kD]; }
  double* G() { return &store_[kG]; }
  double* Bg() { return &store_[kBg]; }
  double* Ba() { return &store_[kBa]; }
  double* Q(size_t i) { return &store_[kKnots + 7 * i]; }
  double* P(size_t i) { return &store_[kKnots + 7 * i + 4]; }
  double sg_ = 1, sa_ = 1, corner_sigma_ = 1;
  ceres::EigenQuaternionManifold qman_;
  PoseManifold pose_man_;
  ceres::SphereManifold<3> sphere_;
  std::unique_ptr<ceres::Problem> problem_;  // Declared last: destroyed before the manifolds it uses.
  std::vector<ceres::ResidualBlockId> gyro_, accel_, corners_;
};

}  // namespace

Status ImuCalibrationOptions::Validate() const {
  if (!(max_time_offset_s >= 0 && max_time_offset_s <= 1)) return InvalidArgumentError("max_time_offset_s must be in [0, 1]");
  if (!(knot_spacing_s >= 0.005 && knot_spacing_s <= 0.5)) return InvalidArgumentError("knot_spacing_s must be in [0.005, 0.5]");
  if (!(camera_rate_hz >= 0)) return InvalidArgumentError("camera_rate_hz must be >= 0 (0: half the frame-set rate)");
  if (!(huber_px > 0) || !(outlier_corner_px > 0) || !(corner_sigma_px > 0)) {
    return InvalidArgumentError("huber_px, outlier_corner_px and corner_sigma_px must be positive");
  }
  if (max_iterations < 1 || threads < 1) return InvalidArgumentError("max_iterations and threads must be >= 1");
  return Status::Ok();
}

std::string ImuCalibrationResult::BriefReport() const {
  const SE3 T_imu_cam0 = T_cam0_imu.Inverse();
  std::string s = fmt::format(
      "cam0 at [{:.4f} {:.4f} {:.4f}] m in the IMU frame, time offset {:.3f} ms (cross-correlation {:.3f} ms); "
      "gyro bias [{:.4f} {:.4f} {:.4f}] rad/s, accel bias [{:.3f} {:.3f} {:.3f}] m/s^2; residuals: {:.3f} px, gyro {:.4f} rad/s, accel {:.3f} m/s^2 "
      "({} frame sets, {} IMU samples)\n",
      T_imu_cam0.translation().x(), T_imu_cam0.translation().y(), T_imu_cam0.translation().z(), 1e3 * time_offset_s, 1e3 * initial_time_offset_s, gyro_bias.x(),
      gyro_bias.y(), gyro_bias.z(), accel_bias.x(), accel_bias.y(), accel_bias.z(), reprojection_rms_px, gyro_rms, accel_rms, frame_sets, imu_samples);
  for (const auto& [name, e] : {std::pair{"before", &before}, std::pair{"after", &after}}) {
    s += fmt::format("  errors {}: corners {} px; gyro {} rad/s; accel {} m/s^2\n", name, e->corner_px.Brief(3), e->gyro.Brief(4), e->accel.Brief(3));
  }
  s += fmt::format("  {} outlier corners left out after the first solve\n", outlier_corners);
  if (has_covariance) {
    s += fmt::format("  std of T_cam0_imu: translation [{:.2f} {:.2f} {:.2f}] mm, rotation [{:.4f} {:.4f} {:.4f}] deg; time offset {:.3f} ms\n",
                     1e3 * translation_std_m.x(), 1e3 * translation_std_m.y(), 1e3 * translation_std_m.z(), rotation_std_deg.x(), rotation_std_deg.y(),
                     rotation_std_deg.z(), 1e3 * time_offset_std_s);
  }
  for (const std::string& w : warnings) s += "  warning: " + w + "\n";
  return s;
}

Result<ImuCalibrationResult> CalibrateImu(const CalibrationTarget& target, const RecordingDetections& det, const std::vector<const CameraModel*>& models,
                                          const std::vector<SE3>& T_cam_cam0, const std::vector<formats::ImuSample>& imu, const ImuNoise& noise,
                                          const ImuCalibrationOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_RETURN_IF_ERROR(noise.Validate());
  const size_t E = det.cameras.size();
  if (models.size() != E || T_cam_cam0.size() != E) return InvalidArgumentError("one model and one T_cam_cam0 per detected camera expected");
  if (imu.size() < 100) return FailedPreconditionError(fmt::format("{} IMU samples: too few for the camera-IMU calibration", imu.size()));
  if (!(noise.gyroscope_noise_density > 0) || !(noise.accelerometer_noise_density > 0)) {
    return InvalidArgumentError("the IMU noise densities must be positive for the camera-IMU calibration");
  }
  ImuCalibrationResult result;
  result.frame_interval_s = FrameInterval(det);
  OMNI_ASSIGN_OR_RETURN(const RigMotion motion, RigMotionFromTarget(target, det, models, T_cam_cam0));
  const AngularSpeeds cams = CameraAngularVelocities(motion, result.frame_interval_s), gyro = GyroSpeeds(imu);
  OMNI_ASSIGN_OR_RETURN(result.initial_time_offset_s, CrossCorrelateTimeOffset(cams, gyro, o.max_time_offset_s));
  const double tau = o.estimate_time_offset ? result.initial_time_offset_s : 0.0;
  if (!o.estimate_time_offset && std::abs(result.initial_time_offset_s) > 1e-3) {  // The cross-correlation alone is good to a few 0.1 ms.
    result.warnings.push_back(
        fmt::format("the time offset is held at 0, but the cross-correlation puts it at {:.1f} ms: the extrinsics will be biased; "
                    "estimate it (without --no-time-offset) unless the clocks are known to agree",
                    1e3 * result.initial_time_offset_s));
  }
  const Eigen::Quaterniond initial_q = CameraImuRotation(cams, gyro, imu, tau);

  SplineLayout layout;
  layout.dt = o.knot_spacing_s;
  layout.t0 = motion.t.front() + tau;
  layout.count = static_cast<int>(std::ceil((motion.t.back() - motion.t.front()) / layout.dt)) + 3;
  ImuSplineProblem problem(layout, initial_q, tau);
  problem.Initialise(motion, imu);
  const double rate = noise.update_rate_hz > 0 ? noise.update_rate_hz : 1.0 / std::max(1e-4, (gyro.t.back() - gyro.t.front()) / (gyro.t.size() - 1));
  result.imu_samples = problem.AddImuResiduals(imu, noise.gyroscope_noise_density * std::sqrt(rate), noise.accelerometer_noise_density * std::sqrt(rate));
  const double camera_rate_hz = o.camera_rate_hz > 0 ? o.camera_rate_hz : 0.5 / result.frame_interval_s;
  OMNI_ASSIGN_OR_RETURN(result.frame_sets, problem.AddCornerResiduals(target, det, models, T_cam_cam0, motion, camera_rate_hz, o));
  if (result.frame_sets < 10) {
    return FailedPreconditionError(fmt::format("{} frame sets for the camera-IMU estimate: at least 10 are needed", result.frame_sets));
  }
  if (!o.estimate_time_offset) problem.HoldTimeOffset();
  result.before = problem.Errors();
  OMNI_RETURN_IF_ERROR(problem.Solve(o));
  // The outlier pass after the solve (the corners against the motion and the IMU), then the
  // solve again without them.
  result.outlier_corners = problem.LeaveOutOutliers(o.outlier_corner_px);
  if (result.outlier_corners > 0) OMNI_RETURN_IF_ERROR(problem.Solve(o));
  result.after = problem.Errors();
  result.has_covariance = problem.Covariance(o.threads, o.estimate_time_offset, &result);
  if (!result.has_covariance) result.warnings.push_back("the covariance of T_cam_imu could not be computed (the problem is rank-deficient)");

  result.T_cam0_imu = problem.T_cam0_imu();
  result.time_offset_s = problem.time_offset_s();
  result.initial_rotation_error_deg = 2 * std::asin(std::min(1.0, (initial_q.conjugate() * result.T_cam0_imu.so3()).vec().norm())) * 180 / M_PI;
  result.gravity_target = problem.gravity();
  result.gyro_bias = problem.gyro_bias();
  result.accel_bias = problem.accel_bias();
  // The per-component rms of the IMU's kinds (the vectors' rms over sqrt(3)).
  result.reprojection_rms_px = result.after.corner_px.rms;
  result.gyro_rms = result.after.gyro.rms / std::sqrt(3.0);
  result.accel_rms = result.after.accel.rms / std::sqrt(3.0);
  return result;
}

}  // namespace omni::calibration
