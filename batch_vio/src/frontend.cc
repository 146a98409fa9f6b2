#include "omni/vio/frontend.h"

#include <chrono>
#include <cmath>
#include <map>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

namespace omni::vio {

Status FrontendOptions::Validate() const {
  if (cylinder_width < 32 || cylinder_height < 32) return InvalidArgumentError("frontend.cylinder_width/height must be >= 32 px");
  if (!(cylinder_fov_deg > 30 && cylinder_fov_deg <= 360)) return InvalidArgumentError("frontend.cylinder_fov_deg must be in (30, 360]");
  if (!(redetect_ratio > 0 && redetect_ratio <= 1)) return InvalidArgumentError("frontend.redetect_ratio must be in (0, 1]");
  if (max_features < 8) return InvalidArgumentError("frontend.max_features must be >= 8");
  if (min_distance_px < 1 || lk_window_px < 5 || lk_levels < 0) return InvalidArgumentError("frontend: bad tracking window settings");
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
  for (int idx : cameras) {
    if (idx < 0 || idx >= rig.num_cameras()) return InvalidArgumentError("camera " + std::to_string(idx) + " is not in the rig");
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
      cv::convertMaps(mx, my, c.map1, c.map2, CV_16SC2);
      f->focal_px_ = std::max(f->focal_px_, f_cyl);
    }
    f->cams_.push_back(std::move(c));
    f->T_cam_imu_.push_back(*rig.cameras[idx].T_cam_imu);
  }
  // Cross-camera pairs: neighbours in the given order whose optical axes are less than 100 deg
  // apart (adjacent fisheyes, 90 deg; a forward stereo pair, 0 deg).
  if (o.cross_camera && cameras.size() >= 2 && rig.HasImuExtrinsics()) {
    const size_t n = cameras.size();
    for (size_t k = 0; k < (n == 2 ? 1 : n); ++k) {
      const size_t j = (k + 1) % n;
      const Eigen::Vector3d zk = f->T_cam_imu_[k].rotation().row(2), zj = f->T_cam_imu_[j].rotation().row(2);
      if (zk.dot(zj) > std::cos(100 * M_PI / 180)) f->cross_pairs_.push_back({k, j}), f->cross_pairs_.push_back({j, k});
    }
  }
  return f;
}

bool Frontend::Pixel(const Camera& c, const Eigen::Vector3d& p, cv::Point2f* out) const {
  Eigen::Vector2d uv;
  const CameraModel& m = c.tracking_model ? *c.tracking_model : *c.model;
  if (!m.Project(p, &uv) || !m.InImage(uv)) return false;
  *out = cv::Point2f(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
  return c.mask.at<uint8_t>(static_cast<int>(out->y), static_cast<int>(out->x)) != 0;
}

void Frontend::MatchAcross(size_t from, size_t to, const std::vector<Feature>& feats, FrontendFrame* out) const {
  const Camera& a = cams_[from];
  const Camera& b = cams_[to];
  if (!a.prev || !b.prev) return;  // prev holds this frame's pyramid once Process ran the camera.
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
  const cv::Size win(o_.lk_window_px, o_.lk_window_px);
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
  std::vector<uint8_t> st1, st2;
  std::vector<float> err;
  cv::calcOpticalFlowPyrLK(*a.prev, *b.prev, pa, pb, st1, err, win, o_.lk_levels, crit, cv::OPTFLOW_USE_INITIAL_FLOW);
  std::vector<cv::Point2f> back = pa;
  cv::calcOpticalFlowPyrLK(*b.prev, *a.prev, pb, back, st2, err, win, o_.lk_levels, crit, cv::OPTFLOW_USE_INITIAL_FLOW);
  // The epipolar plane of each feature: through both camera centres and the feature's ray.
  const Eigen::Vector3d t = T_b_a.translation();
  for (size_t k = 0; k < pa.size(); ++k) {
    if (!st1[k] || !st2[k] || cv::norm(back[k] - pa[k]) > o_.fb_threshold_px) continue;
    const cv::Point2f& q = pb[k];
    if (q.x < 0 || q.y < 0 || q.x >= b.mask.cols || q.y >= b.mask.rows || !b.mask.at<uint8_t>(static_cast<int>(q.y), static_cast<int>(q.x))) continue;
    Eigen::Vector3d bb;
    if (!Bearing(b, q, &bb)) continue;
    const Eigen::Vector3d n = t.cross(T_b_a.rotation() * feats[which[k]].bearing);
    if (n.norm() < 1e-9 || std::abs(n.normalized().dot(bb)) * focal_px_ > o_.cross_epipolar_px) continue;
    out->cross.push_back({feats[which[k]].id, static_cast<int>(from), static_cast<int>(to), bb});
    ++out->cross_matches;
  }
}

bool Frontend::Bearing(const Camera& c, const cv::Point2f& p, Eigen::Vector3d* b) const {
  const Eigen::Vector2d uv(p.x, p.y);
  return c.tracking_model ? c.tracking_model->Unproject(uv, b) : c.model->Unproject(uv, b);
}

Result<FrontendFrame> Frontend::Process(const formats::FrameSet& fs) {
  const auto t0 = std::chrono::steady_clock::now();
  FrontendFrame out;
  out.t_ns = fs.t_ns;
  out.cameras.resize(cams_.size());
  std::vector<bool> processed(cams_.size(), false);
  for (size_t k = 0; k < cams_.size(); ++k) {
    Camera& c = cams_[k];
    if (c.rig_index >= static_cast<int>(fs.images.size()) || !fs.images[c.rig_index]) continue;  // Missing image: no features.
    const formats::CameraImage& img = *fs.images[c.rig_index];
    if (img.encoding != "mono8" || img.width != c.model->width() || img.height != c.model->height()) {
      return InvalidArgumentError("camera " + std::to_string(c.rig_index) + ": expected a mono8 " + std::to_string(c.model->width()) + "x" +
                                  std::to_string(c.model->height()) + " image, got " + img.encoding + " " + std::to_string(img.width) + "x" +
                                  std::to_string(img.height));
    }
    const cv::Mat raw(img.height, img.width, CV_8UC1, const_cast<uint8_t*>(img.data.data()), img.step ? img.step : img.width);
    cv::Mat cur;
    if (c.tracking_model) {
      cv::remap(raw, cur, c.map1, c.map2, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
    } else {
      cur = raw.clone();
    }
    std::vector<cv::Point2f> pts;
    std::vector<uint64_t> ids;
    std::vector<int> ages;
    std::vector<Pyramid> ref_imgs;
    std::vector<cv::Point2f> ref_pts;
    // One pyramid per image, shared by the forward, backward and reference alignments.
    // The tracks are five parallel vectors; this drops the marked entries from all of them.
    auto remove_dropped = [&](const std::vector<bool>& drop, int* counter) {
      size_t w = 0;
      for (size_t i = 0; i < pts.size(); ++i) {
        if (drop[i]) {
          ++*counter;
          continue;
        }
        pts[w] = pts[i], ids[w] = ids[i], ages[w] = ages[i], ref_imgs[w] = ref_imgs[i], ref_pts[w] = ref_pts[i], ++w;
      }
      pts.resize(w), ids.resize(w), ages.resize(w), ref_imgs.resize(w), ref_pts.resize(w);
    };
    auto pyr = std::make_shared<std::vector<cv::Mat>>();
    cv::buildOpticalFlowPyramid(cur, *pyr, cv::Size(o_.lk_window_px, o_.lk_window_px), o_.lk_levels);
    if (c.prev && !c.pts.empty()) {
      std::vector<cv::Point2f> fwd, back;
      std::vector<uint8_t> st1, st2;
      std::vector<float> err;
      const cv::Size win(o_.lk_window_px, o_.lk_window_px);
      const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
      cv::calcOpticalFlowPyrLK(*c.prev, *pyr, c.pts, fwd, st1, err, win, o_.lk_levels, crit);
      back = c.pts;
      cv::calcOpticalFlowPyrLK(*pyr, *c.prev, fwd, back, st2, err, win, o_.lk_levels, crit, cv::OPTFLOW_USE_INITIAL_FLOW);
      std::vector<cv::Point2f> prev_kept;
      for (size_t i = 0; i < c.pts.size(); ++i) {
        const cv::Point2f& p = fwd[i];
        const bool inside = p.x >= 0 && p.y >= 0 && p.x < cur.cols && p.y < cur.rows && c.mask.at<uint8_t>(static_cast<int>(p.y), static_cast<int>(p.x));
        if (!st1[i] || !st2[i] || !inside) continue;
        if (cv::norm(back[i] - c.pts[i]) > o_.fb_threshold_px) {
          ++out.rejected_fb;
          continue;
        }
        pts.push_back(p);
        prev_kept.push_back(c.pts[i]);
        ids.push_back(c.ids[i]);
        ages.push_back(c.ages[i] + 1);
        ref_imgs.push_back(c.ref_imgs[i]);
        ref_pts.push_back(c.ref_pts[i]);
      }
      // RANSAC on the essential matrix of the bearings that lie in front of the camera.
      if (o_.ransac_threshold_px > 0) {
        std::vector<cv::Point2f> n0, n1;
        std::vector<size_t> which;
        for (size_t i = 0; i < pts.size(); ++i) {
          Eigen::Vector3d b0, b1;
          if (!Bearing(c, prev_kept[i], &b0) || !Bearing(c, pts[i], &b1) || b0.z() < 0.3 || b1.z() < 0.3) continue;
          n0.emplace_back(static_cast<float>(b0.x() / b0.z()), static_cast<float>(b0.y() / b0.z()));
          n1.emplace_back(static_cast<float>(b1.x() / b1.z()), static_cast<float>(b1.y() / b1.z()));
          which.push_back(i);
        }
        if (n0.size() >= 12) {
          cv::Mat inliers;
          cv::Mat E = cv::findEssentialMat(n0, n1, 1.0, cv::Point2d(0, 0), cv::RANSAC, 0.999, o_.ransac_threshold_px / focal_px_, inliers);
          if (!E.empty() && inliers.total() == n0.size()) {
            std::vector<bool> drop(pts.size(), false);
            for (size_t j = 0; j < which.size(); ++j) {
              if (!inliers.at<uint8_t>(static_cast<int>(j))) drop[which[j]] = true;
            }
            remove_dropped(drop, &out.rejected_ransac);
          }
        }
      }
    }
    // Re-align every track to its first appearance (one LK call per reference image, starting at
    // the frame-to-frame position).
    if (o_.refine_to_reference && !pts.empty()) {
      std::map<const std::vector<cv::Mat>*, std::vector<size_t>> groups;
      for (size_t i = 0; i < pts.size(); ++i) groups[ref_imgs[i].get()].push_back(i);
      std::vector<bool> drop(pts.size(), false);
      const cv::Size win(o_.lk_window_px, o_.lk_window_px);
      const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.01);
      for (const auto& [data, idx] : groups) {
        std::vector<cv::Point2f> from, to;
        for (size_t i : idx) from.push_back(ref_pts[i]), to.push_back(pts[i]);
        std::vector<uint8_t> st;
        std::vector<float> err;
        cv::calcOpticalFlowPyrLK(*ref_imgs[idx.front()], *pyr, from, to, st, err, win, 1, crit, cv::OPTFLOW_USE_INITIAL_FLOW);
        for (size_t j = 0; j < idx.size(); ++j) {
          const size_t i = idx[j];
          if (!st[j] || cv::norm(to[j] - pts[i]) > o_.refine_max_shift_px) {
            drop[i] = true;
            continue;
          }
          pts[i] = to[j];
        }
      }
      remove_dropped(drop, &out.rejected_refine);
    }
    out.tracked += static_cast<int>(pts.size());
    // Top up the budget with new corners away from the tracked ones.
    // Top up in batches (fewer distinct reference images to align to).
    if (static_cast<int>(pts.size()) < o_.redetect_ratio * o_.max_features) {
      cv::Mat mask = c.mask.clone();
      for (const auto& p : pts) cv::circle(mask, p, o_.min_distance_px, cv::Scalar(0), -1);
      std::vector<cv::Point2f> corners;
      cv::goodFeaturesToTrack(cur, corners, o_.max_features - static_cast<int>(pts.size()), o_.quality_level, o_.min_distance_px, mask);
      for (const auto& p : corners) {
        pts.push_back(p);
        ids.push_back(next_id_++);
        ages.push_back(0);
        ref_imgs.push_back(pyr);
        ref_pts.push_back(p);
        ++out.new_features;
      }
    }
    auto& feats = out.cameras[k];
    std::vector<cv::Point2f> kept_pts;
    std::vector<uint64_t> kept_ids;
    std::vector<int> kept_ages;
    std::vector<Pyramid> kept_refs;
    std::vector<cv::Point2f> kept_ref_pts;
    for (size_t i = 0; i < pts.size(); ++i) {
      Feature f;
      if (!Bearing(c, pts[i], &f.bearing)) continue;
      f.id = ids[i];
      f.uv = Eigen::Vector2f(pts[i].x, pts[i].y);
      f.age = ages[i];
      feats.push_back(f);
      kept_pts.push_back(pts[i]), kept_ids.push_back(ids[i]), kept_ages.push_back(ages[i]);
      kept_refs.push_back(ref_imgs[i]), kept_ref_pts.push_back(ref_pts[i]);
    }
    c.pts = std::move(kept_pts);
    c.ids = std::move(kept_ids);
    c.ages = std::move(kept_ages);
    c.ref_imgs = std::move(kept_refs);
    c.ref_pts = std::move(kept_ref_pts);
    c.prev = pyr;
    processed[k] = true;
  }
  for (const auto& [from, to] : cross_pairs_) {
    if (processed[from] && processed[to]) MatchAcross(from, to, out.cameras[from], &out);
  }
  out.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace omni::vio
