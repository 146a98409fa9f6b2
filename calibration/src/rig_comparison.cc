#include "omni/calibration/rig_comparison.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

namespace omni::calibration {

Result<RigComparison> CompareRigCalibrations(const Rig& ref, const Rig& other, double max_angle_rad) {
  if (ref.num_cameras() != other.num_cameras()) {
    return InvalidArgumentError(fmt::format("{} cameras against {}: the rigs do not match", ref.num_cameras(), other.num_cameras()));
  }
  auto deg = [](const SE3& T) { return 2 * std::asin(std::min(1.0, T.so3().vec().norm())) * 180 / M_PI; };
  RigComparison out;
  for (int c = 0; c < ref.num_cameras(); ++c) {
    const RigCamera& a = ref.cameras[c];
    const RigCamera& b = other.cameras[c];
    std::unique_ptr<CameraModel> scaled;
    const CameraModel* bm = b.model.get();
    if (bm->width() != a.model->width() || bm->height() != a.model->height()) {
      OMNI_ASSIGN_OR_RETURN(scaled, bm->Scaled(a.model->width(), a.model->height()));
      bm = scaled.get();
    }
    CameraComparison cc;
    cc.camera = c;
    cc.projection_max_px = MaxProjectionDifference(*a.model, *bm, 8, &cc.projection_rms_px, nullptr, max_angle_rad);
    if (c > 0) {
      Result<SE3> ta = ref.T_ci_cj(c, c - 1), tb = other.T_ci_cj(c, c - 1);
      if (ta.ok() && tb.ok()) {
        const SE3 e = ta->Inverse() * *tb;
        cc.chain_mm = 1e3 * e.translation().norm();
        cc.chain_deg = deg(e);
      }
    }
    if (a.T_cam_imu && b.T_cam_imu) {
      const SE3 e = a.T_cam_imu->Inverse() * *b.T_cam_imu;
      cc.imu_mm = 1e3 * e.translation().norm();
      cc.imu_deg = deg(e);
      cc.time_shift_ms = 1e3 * (b.timeshift_cam_imu_s - a.timeshift_cam_imu_s);
    }
    out.cameras.push_back(cc);
  }
  return out;
}

std::string RigComparison::ToText() const {
  std::string out;
  for (const CameraComparison& c : cameras) {
    out += fmt::format("cam{}: projections differ by {:.3f} px rms, {:.3f} px at most", c.camera, c.projection_rms_px, c.projection_max_px);
    if (std::isfinite(c.chain_mm)) out += fmt::format("; T_cn_cnm1 {:.3f} mm, {:.4f} deg", c.chain_mm, c.chain_deg);
    if (std::isfinite(c.imu_mm)) out += fmt::format("; T_cam_imu {:.3f} mm, {:.4f} deg; time shift {:.3f} ms", c.imu_mm, c.imu_deg, c.time_shift_ms);
    out += "\n";
  }
  return out;
}

std::string RigComparison::ToJson() const {
  nlohmann::ordered_json j;
  j["cameras"] = nlohmann::ordered_json::array();
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr); };
  for (const CameraComparison& c : cameras) {
    j["cameras"].push_back({{"camera", c.camera},
                            {"projection_rms_px", c.projection_rms_px},
                            {"projection_max_px", c.projection_max_px},
                            {"T_cn_cnm1_mm", num(c.chain_mm)},
                            {"T_cn_cnm1_deg", num(c.chain_deg)},
                            {"T_cam_imu_mm", num(c.imu_mm)},
                            {"T_cam_imu_deg", num(c.imu_deg)},
                            {"time_shift_ms", num(c.time_shift_ms)}});
  }
  return j.dump(2) + "\n";
}

Result<std::string> CompareRigs(const Rig& ref, const Rig& other, double max_angle_rad) {
  OMNI_ASSIGN_OR_RETURN(const RigComparison c, CompareRigCalibrations(ref, other, max_angle_rad));
  return c.ToText();
}

double MaxProjectionDifference(const CameraModel& a, const CameraModel& b, int step, double* rms, Eigen::Vector2d* where, double max_angle_rad) {
  const double min_z = std::cos(max_angle_rad);
  double worst = 0, sum2 = 0;
  int n = 0;
  for (int y = 0; y < a.height(); y += step) {
    for (int x = 0; x < a.width(); x += step) {
      Eigen::Vector3d ray;
      Eigen::Vector2d ua, ub;
      if (!a.Unproject(Eigen::Vector2d(x, y), &ray) || ray.z() < min_z || !a.Project(ray, &ua) || !a.InImage(ua)) continue;
      if (!b.Project(ray, &ub) || !b.InImage(ub)) continue;
      const double e = (ua - ub).norm();
      if (e > worst && where) *where = ua;
      worst = std::max(worst, e);
      sum2 += e * e;
      ++n;
    }
  }
  if (rms) *rms = n ? std::sqrt(sum2 / n) : 0.0;
  return worst;
}

}  // namespace omni::calibration
