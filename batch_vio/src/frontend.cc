#include "omni/vio/frontend.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "lucas_kanade.h"
#include "translation_ransac.h"

namespace omni::vio {
namespace {

internal::LkOptions Lk(int window, int max_level, int max_iterations, double epsilon, bool use_initial) {
  internal::LkOptions o;
  o.window = window;
  o.max_level = max_level;
  o.max_iterations = max_iterations;
  o.epsilon = epsilon;
  o.use_initial = use_initial;
  return o;
}

}  // namespace

Status FrontendOptions::Validate() const {
  if (cylinder_width < 32 || cylinder_height < 32) return InvalidArgumentError("frontend.cylinder_width/height must be >= 32 px");
  if (!(cylinder_fov_deg > 30 && cylinder_fov_deg <= 360)) return InvalidArgumentError("frontend.cylinder_fov_deg must be in (30, 360]");
  if (!(redetect_ratio > 0 && redetect_ratio <= 1)) return InvalidArgumentError("frontend.redetect_ratio must be in (0, 1]");
  if (max_features < 8) return InvalidArgumentError("frontend.max_features must be >= 8");
  if (min_distance_px < 1 || lk_levels < 0 || lk_levels_predicted < 0) return InvalidArgumentError("frontend: bad tracking window settings");
  if (lk_window_px < 5 || lk_window_px > internal::LkPyramid::kMaxWindow)
    return InvalidArgumentError("frontend.lk_window_px must be in [5, " + std::to_string(internal::LkPyramid::kMaxWindow) + "], got " +
                                std::to_string(lk_window_px));
  if (refine_window_px < 5 || refine_window_px > internal::LkPyramid::kMaxWindow || refine_window_px % 2 == 0)
    return InvalidArgumentError("frontend.refine_window_px must be odd and in [5, " + std::to_string(internal::LkPyramid::kMaxWindow) + "], got " +
                                std::to_string(refine_window_px));
  if (cross_lk_levels < 0 || cross_fb_levels < 0) return InvalidArgumentError("frontend.cross_lk_levels and cross_fb_levels must be >= 0");
  if (!(lk_epsilon_px > 0 && lk_epsilon_px <= 1)) return InvalidArgumentError("frontend.lk_epsilon_px must be in (0, 1]");
  if (!(quality_level > 0 && quality_level < 1)) return InvalidArgumentError("frontend.quality_level must be in (0, 1)");
  if (!(fb_threshold_px > 0) || ransac_threshold_px < 0) return InvalidArgumentError("frontend: thresholds must be positive");
  return Status::Ok();
}

Result<std::unique_ptr<Frontend>> Frontend::Create(const Rig& rig, const std::vector<int>& cameras, const FrontendOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  std::unique_ptr<Frontend> f(new Frontend);
  f->o_ = o;
  f->cameras_ = cameras;
  const double f_cyl = o.cylinder_width / (o.cylinder_fov_deg * M_PI / 180.0);
  OMNI_RETURN_IF_ERROR(CheckCameraSelection(rig, cameras));
  for (int idx : cameras) {
    Camera c;
    c.rig_index = idx;
    c.model = rig.cameras[idx].model;
    const CameraModelType t = c.model->type();
    if (t == CameraModelType::kPinholeRadtan || t == CameraModelType::kPinholeEquidistant) {
      // Pinhole cameras are tracked in their own image; bearings through the model.
      c.mask = cv::Mat(c.model->height(), c.model->width(), CV_8UC1, cv::Scalar(255));
      f->focal_px_ = std::max(f->focal_px_, c.model->params()[0]);
    } else {
      Eigen::VectorXd k(4);
      k << f_cyl, f_cyl, 0.5 * (o.cylinder_width - 1), 0.5 * (o.cylinder_height - 1);
      OMNI_ASSIGN_OR_RETURN(c.tracking_model, CameraModel::Create(CameraModelType::kCylindrical, k, o.cylinder_width, o.cylinder_height));
      cv::Mat mx(o.cylinder_height, o.cylinder_width, CV_32FC1), my(o.cylinder_height, o.cylinder_width, CV_32FC1);
      c.mask = cv::Mat(o.cylinder_height, o.cylinder_width, CV_8UC1, cv::Scalar(0));
      for (int v = 0; v < o.cylinder_height; ++v) {
        for (int u = 0; u < o.cylinder_width; ++u) {
          Eigen::Vector3d ray;
          Eigen::Vector2d uv;
          const bool ok = c.tracking_model->Unproject(Eigen::Vector2d(u, v), &ray) && c.model->Project(ray, &uv) && c.model->InImage(uv);
          mx.at<float>(v, u) = ok ? static_cast<float>(uv.x()) : -1.f;
          my.at<float>(v, u) = ok ? static_cast<float>(uv.y()) : -1.f;
          if (ok) c.mask.at<uint8_t>(v, u) = 255;
        }
      }
      cv::erode(c.mask, c.mask, cv::Mat(), cv::Point(-1, -1), 4);  // Keep corners off the image edge.
      OMNI_ASSIGN_OR_RETURN(c.remap,
                            RemapTable::Create(c.model->width(), c.model->height(), o.cylinder_width, o.cylinder_height, mx.ptr<float>(), my.ptr<float>()));
      f->focal_px_ = std::max(f->focal_px_, f_cyl);
    }
    f->cams_.push_back(std::move(c));
    f->T_cam_imu_.push_back(*rig.cameras[idx].T_cam_imu);
  }
  // Cross-camera pairs: every two cameras whose tracking images share at least a tenth of their
  // directions (at infinity: the rig's rotations only), whatever the rig's geometry (adjacent
  // fisheyes of the reference rig share about half; its opposite ones, 180 deg apart, 5%).
  if (o.cross_camera && cameras.size() >= 2 && rig.HasImuExtrinsics()) {
    for (size_t k = 0; k < f->cams_.size(); ++k) {
      for (size_t j = k + 1; j < f->cams_.size(); ++j) {
        if (f->SharedView(k, j) >= kMinSharedView && f->SharedView(j, k) >= kMinSharedView)
          f->cross_pairs_.push_back({k, j}), f->cross_pairs_.push_back({j, k});
      }
    }
  }
  return f;
}

double Frontend::SharedView(size_t from, size_t to) const {
  const Camera& a = cams_[from];
  const Eigen::Matrix3d R_to_from = T_cam_imu_[to].rotation() * T_cam_imu_[from].rotation().transpose();
  int inside = 0, seen = 0;
  for (int v = 0; v < a.mask.rows; v += 4) {
    for (int u = 0; u < a.mask.cols; u += 4) {
      Eigen::Vector3d b;
      if (!a.mask.at<uint8_t>(v, u) || !Bearing(a, cv::Point2f(u, v), &b)) continue;
      cv::Point2f q;
      ++inside;
      seen += Pixel(cams_[to], R_to_from * b, &q);
    }
  }
  return inside ? static_cast<double>(seen) / inside : 0.0;
}

bool Frontend::Project(const Camera& c, const Eigen::Vector3d& p, cv::Point2f* out, bool in_image) const {
  Eigen::Vector2d uv;
  const CameraModel& m = c.tracking_model ? *c.tracking_model : *c.model;
  if (!m.Project(p, &uv) || (in_image && !m.InImage(uv))) return false;
  *out = cv::Point2f(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
  return true;
}

bool Frontend::Pixel(const Camera& c, const Eigen::Vector3d& p, cv::Point2f* out) const {
  return Project(c, p, out, /*in_image=*/true) && c.mask.at<uint8_t>(static_cast<int>(out->y), static_cast<int>(out->x)) != 0;
}

void Frontend::MatchAcross(size_t from, size_t to, const std::vector<Feature>& feats, FrontendFrame* out) const {
  const Camera& a = cams_[from];
  const Camera& b = cams_[to];
  const SE3 T_b_a = T_cam_imu_[to] * T_cam_imu_[from].Inverse();
  std::vector<cv::Point2f> pa, pb;
  std::vector<size_t> which;
  for (size_t i = 0; i < feats.size(); ++i) {
    cv::Point2f guess;
    if (!Pixel(b, T_b_a * (o_.cross_depth_m * feats[i].bearing), &guess)) continue;
    pa.emplace_back(feats[i].uv.x(), feats[i].uv.y());
    pb.push_back(guess);
    which.push_back(i);
  }
  if (pa.empty()) return;
  std::vector<uint8_t> st1, st2;
  internal::TrackLk(*a.prev, *b.prev, pa, &pb, &st1, Lk(o_.lk_window_px, std::min(o_.lk_levels, o_.cross_lk_levels), 30, 0.01, true));
  // A translation-only match is checked by tracking it back; an affine one by its re-alignment
  // (which must converge near the search's result) and the epipolar test below: the backward
  // search added nothing there (the same ATE on 42 30 s flights) and cost 1.6% of omni vio.
  std::vector<cv::Point2f> back = pa;
  if (o_.cross_affine) {
    st2.assign(pa.size(), 1);
  } else {
    internal::TrackLk(*b.prev, *a.prev, pb, &back, &st2, Lk(o_.lk_window_px, std::min(o_.lk_levels, o_.cross_fb_levels), 30, 0.01, true));
  }
  // The epipolar plane of each feature: through both camera centres and the feature's ray.
  const Eigen::Vector3d t = T_b_a.translation();
  for (size_t k = 0; k < pa.size(); ++k) {
    if (!st1[k] || !st2[k] || cv::norm(back[k] - pa[k]) > o_.fb_threshold_px) continue;
    if (o_.cross_affine) {
      // The match re-aligned with an affine warp, started from the local map between the two
      // cylinders at the assumed depth (cameras far apart see the patch sheared and scaled).
      const cv::Point2f p0 = pa[k];
      cv::Point2f c0, cx, cy;
      Eigen::Vector3d r0, rx, ry;
      const bool seeded = Bearing(a, p0, &r0) && Bearing(a, p0 + cv::Point2f(1, 0), &rx) && Bearing(a, p0 + cv::Point2f(0, 1), &ry) &&
                          Project(b, T_b_a * (o_.cross_depth_m * r0), &c0) && Project(b, T_b_a * (o_.cross_depth_m * rx), &cx) &&
                          Project(b, T_b_a * (o_.cross_depth_m * ry), &cy);
      if (!seeded) continue;
      cv::Matx22f A(cx.x - c0.x, cy.x - c0.x, cx.y - c0.y, cy.y - c0.y);  // d(pixel in b) / d(pixel in a).
      internal::AffineOptions ao;
      ao.window = o_.refine_window_px;
      cv::Point2f q = pb[k];
      if (!internal::AlignAffine(*a.prev, p0, *b.prev, &q, &A, ao) || cv::norm(q - pb[k]) > o_.refine_max_shift_px) continue;
      pb[k] = q;
    }
    const cv::Point2f& q = pb[k];
    if (q.x < 0 || q.y < 0 || q.x >= b.mask.cols || q.y >= b.mask.rows || !b.mask.at<uint8_t>(static_cast<int>(q.y), static_cast<int>(q.x))) continue;
    Eigen::Vector3d bb;
    if (!Bearing(b, q, &bb)) continue;
    const Eigen::Vector3d n = t.cross(T_b_a.rotation() * feats[which[k]].bearing);
    if (n.norm() < 1e-9 || std::abs(n.normalized().dot(bb)) * focal_px_ > o_.cross_epipolar_px) continue;
    out->cross.push_back({feats[which[k]].id, static_cast<int>(from), static_cast<int>(to), bb});
  }
}

Eigen::Matrix3d Frontend::CameraRotation(size_t k, const Eigen::Matrix3d& R_imu) const {
  const Eigen::Matrix3d& R_cam_imu = T_cam_imu_[k].rotation();
  return R_cam_imu * R_imu.transpose() * R_cam_imu.transpose();
}

bool Frontend::Bearing(const Camera& c, const cv::Point2f& p, Eigen::Vector3d* b) const {
  const Eigen::Vector2d uv(p.x, p.y);
  return c.tracking_model ? c.tracking_model->Unproject(uv, b) : c.model->Unproject(uv, b);
}

namespace {

// SplitMix64's finalizer: a well-mixed 64-bit value from any input.
uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace

Frontend::OracleTracks Frontend::WithNoise(const OracleTracks& tracks, double sigma_px, double focal_px, uint64_t seed) {
  OracleTracks out = tracks;
  const double sigma = sigma_px / focal_px;
  const uint64_t h_seed = Mix64(seed);
  for (auto& [t_ns, points] : out) {
    const uint64_t h_frame = Mix64(h_seed ^ static_cast<uint64_t>(t_ns));
    for (formats::TrackPoint& p : points) {
      const uint64_t h = Mix64(h_frame ^ (static_cast<uint64_t>(p.camera) << 32 | p.id));
      const uint64_t h2 = Mix64(h);
      // Box-Muller from two uniforms in (0, 1].
      const double u1 = (static_cast<double>(h >> 11) + 1.0) * 0x1.0p-53, u2 = static_cast<double>(h2 >> 11) * 0x1.0p-53;
      const double r = sigma * std::sqrt(-2.0 * std::log(u1));
      const Eigen::Vector3d b = p.bearing.cast<double>().normalized();
      const Eigen::Vector3d e1 = b.unitOrthogonal(), e2 = b.cross(e1);
      p.bearing = (b + r * std::cos(2 * M_PI * u2) * e1 + r * std::sin(2 * M_PI * u2) * e2).normalized().cast<float>();
    }
  }
  return out;
}

Result<FrontendFrame> Frontend::ProcessOracle(const formats::FrameSet& fs) {
  auto it = oracle_->find(fs.t_ns);
  if (it == oracle_->end()) return NotFoundError(fmt::format("oracle tracks: none for the frame set at {:.3f} s", fs.t_ns * 1e-9));
  FrontendFrame out;
  out.t_ns = fs.t_ns;
  out.cameras.resize(cams_.size());
  std::map<int, size_t> selected;  // Rig index -> index into cams_.
  for (size_t k = 0; k < cams_.size(); ++k) selected[cams_[k].rig_index] = k;
  std::map<uint32_t, std::vector<std::pair<size_t, Eigen::Vector3d>>> seen;  // Point id -> (camera, bearing), this frame.
  for (const formats::TrackPoint& p : it->second) {
    auto cam = selected.find(p.camera);
    if (cam == selected.end()) continue;
    seen[p.id].push_back({cam->second, p.bearing.cast<double>().normalized()});
  }
  const double dt = last_t_ns_ >= 0 ? (fs.t_ns - last_t_ns_) * 1e-9 : 0.0;
  std::map<uint32_t, size_t> owners;
  oracle_cross_.clear();
  for (auto& [id, obs] : seen) {
    auto prev = oracle_owner_.find(id);
    size_t owner = prev != oracle_owner_.end() ? prev->second : obs.front().first;
    const auto own = std::find_if(obs.begin(), obs.end(), [&](const auto& o) { return o.first == owner; });
    if (own == obs.end()) continue;  // The owner lost it: the track ended.
    Camera& c = cams_[owner];
    Feature f;
    f.id = id;
    f.bearing = own->second;
    cv::Point2f uv;
    if (!Pixel(c, f.bearing, &uv)) continue;  // Outside the tracking image.
    f.uv = Eigen::Vector2f(uv.x, uv.y);
    if (prev != oracle_owner_.end()) {
      auto b = oracle_bearings_.find(id);
      f.age = b->second.second + 1;
      if (dt > 0) f.velocity = (f.bearing - b->second.first) / dt;
    } else {
      ++out.new_features;
    }
    owners[id] = owner;
    out.cameras[owner].push_back(f);
    for (const auto& [k, bearing] : obs) {
      cv::Point2f q;
      const bool paired = std::find(cross_pairs_.begin(), cross_pairs_.end(), std::make_pair(owner, k)) != cross_pairs_.end();
      if (k != owner && paired && Pixel(cams_[k], bearing, &q)) oracle_cross_.push_back({id, static_cast<int>(owner), static_cast<int>(k), bearing});
    }
  }
  oracle_bearings_.clear();
  for (size_t k = 0; k < out.cameras.size(); ++k) {
    for (const Feature& f : out.cameras[k]) oracle_bearings_[static_cast<uint32_t>(f.id)] = {f.bearing, f.age};
  }
  oracle_owner_ = std::move(owners);
  for (Camera& c : cams_) c.in_frame = true;
  last_t_ns_ = fs.t_ns;
  return out;
}

Result<FrontendFrame> Frontend::Process(const formats::FrameSet& fs) {
  if (oracle_) return ProcessOracle(fs);
  const auto t0 = std::chrono::steady_clock::now();
  FrontendFrame out;
  out.t_ns = fs.t_ns;
  out.cameras.resize(cams_.size());
  // Between keyframes a track's position only seeds the keyframe's re-alignment to its first
  // appearance (RefineToReference, to 0.01 px) and the checks: a coarser stop suffices.
  // The gyro's rotation since a camera's last image, integrated once per distinct last stamp (the
  // cameras of a rig share it unless one missed an image).
  std::map<int64_t, std::optional<Eigen::Matrix3d>> rotation_since;
  const auto rotation = [&](int64_t t0) -> const std::optional<Eigen::Matrix3d>& {
    auto it = rotation_since.find(t0);
    if (it == rotation_since.end()) it = rotation_since.emplace(t0, predict_rotation_ ? predict_rotation_(t0, fs.t_ns) : std::nullopt).first;
    return it->second;
  };
  for (size_t k = 0; k < cams_.size(); ++k) {
    Camera& c = cams_[k];
    c.in_frame = false;
    // Missing image: no features in this frame; tracking goes on from the last image.
    if (c.rig_index >= static_cast<int>(fs.images.size()) || !fs.images[c.rig_index]) continue;
    OMNI_ASSIGN_OR_RETURN(const Pyramid pyr, TrackingPyramid(c, *fs.images[c.rig_index]));
    // The gyro's rotation since the camera's last image, which also carries on its rotation since
    // its last keyframe (for the keyframe's RANSAC).
    const std::optional<Eigen::Matrix3d> R_imu = c.prev ? rotation(c.prev_t_ns) : std::nullopt;
    if (c.R_kf_imu && R_imu) {
      c.R_kf_imu = (*c.R_kf_imu * *R_imu).eval();
    } else {
      c.R_kf_imu.reset();
    }
    std::vector<Track> tracks = TrackInto(k, c, *pyr, R_imu, &out);
    TopUp(c, pyr, &tracks, &out);
    Emit(k, c, fs.t_ns, &tracks, &out);
    c.prev = pyr;
    c.prev_t_ns = fs.t_ns;
    c.in_frame = true;
  }
  last_t_ns_ = fs.t_ns;
  out.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

Result<Frontend::Pyramid> Frontend::TrackingPyramid(const Camera& c, const formats::CameraImage& img) const {
  if (img.encoding != "mono8" || img.width != c.model->width() || img.height != c.model->height()) {
    return InvalidArgumentError("camera " + std::to_string(c.rig_index) + ": expected a mono8 " + std::to_string(c.model->width()) + "x" +
                                std::to_string(c.model->height()) + " image, got " + img.encoding + " " + std::to_string(img.width) + "x" +
                                std::to_string(img.height));
  }
  const cv::Mat raw(img.height, img.width, CV_8UC1, const_cast<uint8_t*>(img.data.data()), img.step ? img.step : img.width);
  // One pyramid per image, shared by the forward, backward, reference and cross-camera
  // alignments.
  auto pyr = c.tracking_model ? std::make_shared<internal::LkPyramid>(c.remap.out_width(), c.remap.out_height())
                              : std::make_shared<internal::LkPyramid>(raw.cols, raw.rows);
  const cv::Mat cur = pyr->base();  // A view of it (Build adds levels).
  if (c.tracking_model) {
    c.remap.Apply(raw.data, raw.step, cur.data, cur.step);
  } else {
    raw.copyTo(cur);
  }
  pyr->Build(o_.lk_levels, o_.lk_window_px);
  return Pyramid(pyr);
}

std::vector<Frontend::Track> Frontend::TrackInto(size_t k, const Camera& c, const internal::LkPyramid& pyr, const std::optional<Eigen::Matrix3d>& R_imu,
                                                 FrontendFrame* out) const {
  std::vector<Track> tracks;
  if (!c.prev || c.tracks.empty()) return tracks;
  const cv::Mat& cur = pyr.level(0);
  std::vector<cv::Point2f> prev_pts, fwd, back;
  for (const Track& tr : c.tracks) prev_pts.push_back(tr.pt);
  std::vector<uint8_t> st1, st2;
  // The gyro's prediction: each bearing turned by the camera's rotation since its last image.
  if (R_imu) {
    const Eigen::Matrix3d R_cur_prev = CameraRotation(k, *R_imu);
    fwd.resize(prev_pts.size());
    for (size_t i = 0; i < prev_pts.size(); ++i) {
      if (!Pixel(c, R_cur_prev * c.tracks[i].bearing, &fwd[i])) fwd[i] = prev_pts[i];
    }
  }
  const int levels = R_imu ? std::min(o_.lk_levels, o_.lk_levels_predicted) : o_.lk_levels;
  internal::TrackLk(*c.prev, pyr, prev_pts, &fwd, &st1, Lk(o_.lk_window_px, levels, 30, o_.lk_epsilon_px, R_imu.has_value()));
  ++(R_imu ? out->predicted : out->unpredicted);
  // The backward pass starts where a consistent track ends (its origin). Where the gyro
  // predicted the forward one, the base level suffices (two levels: omni vio 3.6% slower,
  // four cameras' mean ATE on 42 30 s flights 0.283 / 0.318 / 0.498 cm on the three sets
  // against 0.280 / 0.327 / 0.441); unpredicted, two levels catch more of the tracks a fast
  // turn threw off (at 300 deg/s: 369 of 1205 kept tracks more than 1 px off, 534 of 1413 on
  // the base level alone).
  back = prev_pts;
  internal::TrackLk(pyr, *c.prev, fwd, &back, &st2, Lk(o_.lk_window_px, R_imu ? 0 : std::min(o_.lk_levels, 1), 30, o_.lk_epsilon_px, true));
  for (size_t i = 0; i < prev_pts.size(); ++i) {
    const cv::Point2f& p = fwd[i];
    const bool inside = p.x >= 0 && p.y >= 0 && p.x < cur.cols && p.y < cur.rows && c.mask.at<uint8_t>(static_cast<int>(p.y), static_cast<int>(p.x));
    if (!st1[i] || !st2[i] || !inside) continue;
    if (cv::norm(back[i] - prev_pts[i]) > o_.fb_threshold_px) {
      ++out->rejected_fb;
      continue;
    }
    Track tr = c.tracks[i];
    tr.pt = p;
    ++tr.age;
    tracks.push_back(std::move(tr));
  }
  return tracks;
}

// New corners away from the tracked ones, in batches (fewer distinct reference images to align
// to): only below redetect_ratio of the budget.
void Frontend::TopUp(const Camera& c, const Pyramid& pyr, std::vector<Track>* tracks, FrontendFrame* out) {
  if (!(static_cast<int>(tracks->size()) < o_.redetect_ratio * o_.max_features)) return;
  cv::Mat mask = c.mask.clone();
  for (const Track& tr : *tracks) cv::circle(mask, tr.pt, o_.min_distance_px, cv::Scalar(0), -1);
  std::vector<cv::Point2f> corners;
  cv::goodFeaturesToTrack(pyr->level(0), corners, o_.max_features - static_cast<int>(tracks->size()), o_.quality_level, o_.min_distance_px, mask);
  for (const auto& p : corners) {
    Track tr;
    tr.pt = tr.ref_pt = p, tr.id = next_id_++, tr.ref_img = pyr;
    tracks->push_back(std::move(tr));
    ++out->new_features;
  }
}

void Frontend::Emit(size_t k, Camera& c, int64_t t_ns, std::vector<Track>* tracks, FrontendFrame* out) const {
  c.tracks.clear();
  const double dt = c.prev ? (t_ns - c.prev_t_ns) * 1e-9 : 0.0;
  for (Track& tr : *tracks) {
    Feature f;
    if (!Bearing(c, tr.pt, &f.bearing)) continue;
    f.id = tr.id;
    f.uv = Eigen::Vector2f(tr.pt.x, tr.pt.y);
    f.age = tr.age;
    if (tr.age > 0 && dt > 0) f.velocity = (f.bearing - tr.bearing) / dt;
    tr.bearing = f.bearing;
    out->cameras[k].push_back(f);
    c.tracks.push_back(std::move(tr));
  }
}

std::vector<bool> Frontend::RefineToReference(Camera& c) const {
  std::vector<bool> drop(c.tracks.size(), false);
  if (o_.refine_affine) {
    internal::AffineOptions ao;
    ao.window = o_.refine_window_px;
    for (size_t i = 0; i < c.tracks.size(); ++i) {
      Track& tr = c.tracks[i];
      if (tr.ref_img == c.prev) continue;  // A new corner is its own reference.
      if (!tr.ref_template) {
        auto t = std::make_shared<internal::AffineTemplate>();
        t->Build(*tr.ref_img, tr.ref_pt, ao.window);  // A failed build is kept (not ok): the track is dropped below.
        tr.ref_template = std::move(t);
      }
      cv::Point2f p = tr.pt;
      cv::Matx22f A = tr.ref_A;
      if (!internal::AlignAffine(*tr.ref_template, *c.prev, &p, &A, ao) || cv::norm(p - tr.pt) > o_.refine_max_shift_px) {
        drop[i] = true;
        continue;
      }
      tr.pt = p, tr.ref_A = A;
    }
    return drop;
  }
  // Translation only: one LK call per reference image, starting at the tracked position, on the
  // finest level only (the tracked position is already within a pixel or two).
  std::map<const internal::LkPyramid*, std::vector<size_t>> groups;
  for (size_t i = 0; i < c.tracks.size(); ++i) {
    if (c.tracks[i].ref_img != c.prev) groups[c.tracks[i].ref_img.get()].push_back(i);  // New corners are their own reference.
  }
  for (const auto& [ref, idx] : groups) {
    std::vector<cv::Point2f> from, to;
    for (size_t i : idx) from.push_back(c.tracks[i].ref_pt), to.push_back(c.tracks[i].pt);
    std::vector<uint8_t> st;
    internal::TrackLk(*ref, *c.prev, from, &to, &st, Lk(o_.lk_window_px, 0, 20, 0.01, true));
    for (size_t j = 0; j < idx.size(); ++j) {
      Track& tr = c.tracks[idx[j]];
      if (!st[j] || cv::norm(to[j] - tr.pt) > o_.refine_max_shift_px) {
        drop[idx[j]] = true;
        continue;
      }
      tr.pt = to[j];
    }
  }
  return drop;
}

void Frontend::DropTracks(Camera& c, std::vector<Feature>* feats, const std::vector<bool>& drop) {
  size_t w = 0;
  for (size_t i = 0; i < c.tracks.size(); ++i) {
    if (drop[i]) continue;
    c.tracks[w] = std::move(c.tracks[i]);
    (*feats)[w] = (*feats)[i];
    ++w;
  }
  c.tracks.resize(w);
  feats->resize(w);
}

void Frontend::RejectOutliers(Camera& c, const std::optional<Eigen::Matrix3d>& R_cur_kf, std::vector<Feature>* feats, FrontendFrame* frame) const {
  // The tracks seen in the last keyframe and this one (`which`), and per one whether it is an
  // inlier; too few (or a failed RANSAC) leave every track.
  std::vector<size_t> which;
  std::vector<uint8_t> inlier;
  if (R_cur_kf) {
    // The rotation known: RANSAC on the translation's direction, over every track seen in both.
    std::vector<Eigen::Vector3d> b0, b1;
    for (size_t i = 0; i < c.tracks.size(); ++i) {
      if (!c.tracks[i].at_keyframe) continue;
      b0.push_back(*R_cur_kf * c.tracks[i].kf_bearing);
      b1.push_back((*feats)[i].bearing);
      which.push_back(i);
    }
    if (which.size() < 12) return;
    internal::TranslationRansacOptions ro;
    ro.threshold_rad = o_.ransac_threshold_px / focal_px_;
    inlier = internal::TranslationRansac(b0, b1, ro).inliers;
  } else {
    // RANSAC on the essential matrix, on the bearings of the tracks that lie in front of the
    // camera in both.
    std::vector<cv::Point2f> n0, n1;
    for (size_t i = 0; i < c.tracks.size(); ++i) {
      const Track& tr = c.tracks[i];
      const Eigen::Vector3d& b0 = tr.kf_bearing;
      const Eigen::Vector3d& b1 = (*feats)[i].bearing;
      if (!tr.at_keyframe || b0.z() < 0.3 || b1.z() < 0.3) continue;
      n0.emplace_back(static_cast<float>(b0.x() / b0.z()), static_cast<float>(b0.y() / b0.z()));
      n1.emplace_back(static_cast<float>(b1.x() / b1.z()), static_cast<float>(b1.y() / b1.z()));
      which.push_back(i);
    }
    if (which.size() < 12) return;
    cv::Mat mask;
    cv::Mat E = cv::findEssentialMat(n0, n1, 1.0, cv::Point2d(0, 0), cv::RANSAC, 0.999, o_.ransac_threshold_px / focal_px_, mask);
    if (E.empty() || mask.total() != which.size()) return;
    inlier.assign(mask.ptr<uint8_t>(), mask.ptr<uint8_t>() + mask.total());
  }
  std::vector<bool> drop(c.tracks.size(), false);
  for (size_t j = 0; j < which.size(); ++j) {
    if (!inlier[j]) drop[which[j]] = true, ++frame->rejected_ransac;
  }
  DropTracks(c, feats, drop);
}

Status Frontend::CompleteKeyframe(FrontendFrame* frame) {
  if (frame->keyframe_completed) return Status::Ok();
  if (frame->cameras.size() != cams_.size() || frame->t_ns != last_t_ns_)
    return FailedPreconditionError("CompleteKeyframe: the frame is not the last one processed");
  if (oracle_) {
    frame->cross = oracle_cross_;
    frame->keyframe_completed = true;
    return Status::Ok();
  }
  const auto t0 = std::chrono::steady_clock::now();
  for (size_t k = 0; k < cams_.size(); ++k) {
    Camera& c = cams_[k];
    std::vector<Feature>& feats = frame->cameras[k];
    if (!c.in_frame) continue;
    if (feats.size() != c.tracks.size()) return FailedPreconditionError("CompleteKeyframe: the frame is not the last one processed");
    if (o_.refine_to_reference) {
      std::vector<bool> drop = RefineToReference(c);
      for (size_t i = 0; i < c.tracks.size(); ++i) {
        if (!drop[i] && !Bearing(c, c.tracks[i].pt, &feats[i].bearing)) drop[i] = true;
        if (drop[i]) {
          ++frame->rejected_refine;
          continue;
        }
        feats[i].uv = Eigen::Vector2f(c.tracks[i].pt.x, c.tracks[i].pt.y);
        c.tracks[i].bearing = feats[i].bearing;  // The next frame's motion is measured from the re-aligned position.
      }
      DropTracks(c, &feats, drop);
    }
    if (o_.ransac_threshold_px > 0) {
      // The gyro's rotation since the camera's last keyframe, turned into the camera frame (put
      // together by Process, on its thread: the estimator's IMU is not to be read from here).
      std::optional<Eigen::Matrix3d> R_cur_kf;
      if (c.R_kf_imu) R_cur_kf = CameraRotation(k, *c.R_kf_imu);
      RejectOutliers(c, R_cur_kf, &feats, frame);
    }
    for (size_t i = 0; i < c.tracks.size(); ++i) c.tracks[i].at_keyframe = true, c.tracks[i].kf_bearing = feats[i].bearing;
    c.R_kf_imu = Eigen::Matrix3d::Identity();
  }
  for (const auto& [from, to] : cross_pairs_) {
    if (cams_[from].in_frame && cams_[to].in_frame) MatchAcross(from, to, frame->cameras[from], frame);
  }
  frame->keyframe_completed = true;
  frame->ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return Status::Ok();
}

}  // namespace omni::vio
