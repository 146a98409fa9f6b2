#include "omni/depth/virtual_stereo.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace omni::depth {
namespace {

Eigen::Matrix3d RotY(double a) {
  Eigen::Matrix3d R;
  R << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return R;
}

double Deg(double d) { return d * M_PI / 180.0; }

// One side of a pair: the fisheye, the virtual view's geometry and (with a Kalibr pair
// calibration) the calibrated model of the virtual view.
struct Side {
  int camera = 0;
  double yaw = 0;
  Eigen::Matrix3d R_cam_virt_ideal;               // The ideal yawed view in its fisheye.
  SE3 T_body_virt;                                // The view used for the geometry (calibrated when given).
  std::shared_ptr<const CameraModel> calibrated;  // Pixel model of the virtual view, or null.
};

}  // namespace

const char* ToString(RectifiedProjection p) { return p == RectifiedProjection::kPinhole ? "pinhole" : "cylindrical"; }

Result<RectifiedProjection> RectifiedProjectionFromString(std::string_view s) {
  if (s == "pinhole") return RectifiedProjection::kPinhole;
  if (s == "cylindrical") return RectifiedProjection::kCylindrical;
  return InvalidArgumentError("unknown rectified projection '" + std::string(s) + "' (expected pinhole or cylindrical)");
}

Status VirtualStereoOptions::Validate() const {
  if (width < 16 || height < 16 || width > 4096 || height > 4096) return InvalidArgumentError("stereo.width/height must be 16..4096 px");
  if (!(fov_deg > 10 && fov_deg < 170)) return InvalidArgumentError("stereo.fov_deg must be in (10, 170)");
  if (!(yaw_deg >= 0 && yaw_deg <= 90)) return InvalidArgumentError("stereo.yaw_deg must be in [0, 90]");
  OMNI_RETURN_IF_ERROR(RectifiedProjectionFromString(projection).status().WithContext("stereo.projection"));
  if (extrinsics != "chain" && extrinsics != "imu") return InvalidArgumentError("stereo.extrinsics must be chain or imu, got '" + extrinsics + "'");
  if (pairs.size() % 2 != 0) return InvalidArgumentError("stereo.pairs must list two camera indices per pair");
  for (size_t i = 0; i + 1 < pairs.size(); i += 2) {
    if (pairs[i] == pairs[i + 1]) return InvalidArgumentError("stereo.pairs: a pair needs two different cameras");
  }
  return Status::Ok();
}

std::string StereoPair::Name() const { return std::to_string(left_camera) + "-" + std::to_string(right_camera); }

Eigen::Vector3d StereoPair::Ray(double u, double v) const {
  const double x = (u - cx) / f, y = (v - cy) / f;
  if (projection == RectifiedProjection::kPinhole) return Eigen::Vector3d(x, y, 1.0);
  return Eigen::Vector3d(x, std::sin(y), std::cos(y));
}

namespace {

Status BuildMaps(const Rig& rig, const std::vector<SE3>& T_body_cam, const StereoPair& pair, const Eigen::Matrix3d& R_body_rect, const Side& side,
                 const VirtualStereoOptions& o, RemapTable* remap, cv::Mat* valid) {
  const CameraModel& fisheye = *rig.cameras[side.camera].model;
  const SE3 T_cam_body = T_body_cam[side.camera].Inverse();
  const Eigen::Matrix3d R_virt_rect = side.T_body_virt.rotation().transpose() * R_body_rect;
  const Eigen::Matrix3d R_cam_rect = T_cam_body.rotation() * R_body_rect;
  // The ideal virtual view's pinhole intrinsics (what a calibrated virtual view's pixels refer to).
  const double fv = 0.5 * o.width / std::tan(Deg(o.fov_deg) / 2), cxv = 0.5 * (o.width - 1), cyv = 0.5 * (o.height - 1);
  cv::Mat mx(pair.height, pair.width, CV_32FC1), my(pair.height, pair.width, CV_32FC1);
  *valid = cv::Mat(pair.height, pair.width, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < pair.height; ++v) {
    for (int u = 0; u < pair.width; ++u) {
      const Eigen::Vector3d ray = pair.Ray(u, v);
      Eigen::Vector3d ray_cam;
      if (side.calibrated) {
        Eigen::Vector2d q;
        if (!side.calibrated->Project(R_virt_rect * ray, &q)) {
          mx.at<float>(v, u) = my.at<float>(v, u) = -1;
          continue;
        }
        ray_cam = side.R_cam_virt_ideal * Eigen::Vector3d((q.x() - cxv) / fv, (q.y() - cyv) / fv, 1.0);
      } else {
        ray_cam = R_cam_rect * ray;
      }
      Eigen::Vector2d uv;
      const bool ok = fisheye.Project(ray_cam, &uv) && uv.x() >= 0 && uv.y() >= 0 && uv.x() <= fisheye.width() - 1 && uv.y() <= fisheye.height() - 1;
      mx.at<float>(v, u) = ok ? static_cast<float>(uv.x()) : -1.f;
      my.at<float>(v, u) = ok ? static_cast<float>(uv.y()) : -1.f;
      if (ok) valid->at<uint8_t>(v, u) = 255;
    }
  }
  if (cv::countNonZero(*valid) == 0) {
    return FailedPreconditionError("stereo pair " + pair.Name() + ": camera " + std::to_string(side.camera) +
                                   " sees nothing of its rectified view (wrong pair or yaw?)");
  }
  OMNI_ASSIGN_OR_RETURN(*remap, RemapTable::Create(fisheye.width(), fisheye.height(), pair.width, pair.height, mx.ptr<float>(), my.ptr<float>()));
  return Status::Ok();
}

}  // namespace

Result<std::vector<SE3>> CameraPosesInBody(const Rig& rig, const VirtualStereoOptions& o) {
  if (!rig.HasImuExtrinsics()) return FailedPreconditionError("virtual stereo needs every camera's T_cam_imu");
  std::vector<SE3> T_body_cam;
  bool chain = o.extrinsics == "chain";
  for (int i = 1; i < rig.num_cameras(); ++i) chain = chain && rig.cameras[i].T_cn_cnm1.has_value();
  for (int i = 0; i < rig.num_cameras(); ++i) {
    if (chain && i > 0) {
      T_body_cam.push_back(T_body_cam.back() * rig.cameras[i].T_cn_cnm1->Inverse());
    } else {
      T_body_cam.push_back(rig.cameras[i].T_cam_imu->Inverse());
    }
  }
  return T_body_cam;
}

Result<std::vector<StereoPair>> BuildStereoPairs(const Rig& rig, const VirtualStereoOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_ASSIGN_OR_RETURN(const RectifiedProjection projection, RectifiedProjectionFromString(o.projection));
  OMNI_ASSIGN_OR_RETURN(const std::vector<SE3> T_body_cam, CameraPosesInBody(rig, o));
  std::vector<int> pairs = o.pairs;
  const int n = rig.num_cameras();
  if (pairs.empty()) {
    if (n < 2) return FailedPreconditionError("virtual stereo needs at least two cameras");
    for (int i = 0; i < (n == 2 ? 1 : n); ++i) pairs.push_back(i), pairs.push_back((i + 1) % n);
  }
  for (int c : pairs) {
    if (c < 0 || c >= n) return InvalidArgumentError("stereo.pairs: camera " + std::to_string(c) + " is not in the rig (" + std::to_string(n) + " cameras)");
  }
  const size_t num_pairs = pairs.size() / 2;
  if (!o.calibrations.empty() && o.calibrations.size() != num_pairs) {
    return InvalidArgumentError("stereo.calibrations: " + std::to_string(o.calibrations.size()) + " files for " + std::to_string(num_pairs) + " pairs");
  }
  const double yaw = Deg(o.yaw_deg);
  std::vector<StereoPair> out;
  for (size_t k = 0; k < num_pairs; ++k) {
    Side a, b;
    a.camera = pairs[2 * k];
    b.camera = pairs[2 * k + 1];
    const SE3& T_body_ca = T_body_cam[a.camera];
    const SE3& T_body_cb = T_body_cam[b.camera];
    // The yaw signs whose optical axes agree best.
    double best = -2;
    for (double sa : {-1.0, 1.0}) {
      for (double sb : {-1.0, 1.0}) {
        const Eigen::Vector3d za = T_body_ca.rotation() * RotY(sa * yaw).col(2), zb = T_body_cb.rotation() * RotY(sb * yaw).col(2);
        if (za.dot(zb) > best) best = za.dot(zb), a.yaw = sa * yaw, b.yaw = sb * yaw;
      }
    }
    a.R_cam_virt_ideal = RotY(a.yaw);
    b.R_cam_virt_ideal = RotY(b.yaw);
    a.T_body_virt = T_body_ca * SE3(a.R_cam_virt_ideal, Eigen::Vector3d::Zero());
    b.T_body_virt = T_body_cb * SE3(b.R_cam_virt_ideal, Eigen::Vector3d::Zero());
    bool from_calibration = false;
    if (!o.calibrations.empty()) {
      Result<Rig> cal = LoadKalibrCamchain(o.calibrations[k]);
      if (!cal.ok()) return cal.status().WithContext("stereo.calibrations[" + std::to_string(k) + "]");
      if (cal->num_cameras() != 2 || !cal->cameras[1].T_cn_cnm1) {
        return InvalidArgumentError(o.calibrations[k] + ": expected a Kalibr pair (cam0, cam1 with T_cn_cnm1)");
      }
      a.calibrated = cal->cameras[0].model;
      b.calibrated = cal->cameras[1].model;
      b.T_body_virt = a.T_body_virt * cal->cameras[1].T_cn_cnm1->Inverse();
      from_calibration = true;
    }
    const Eigen::Vector3d ydown = T_body_ca.rotation().col(1) + T_body_cb.rotation().col(1);
    Eigen::Matrix3d R_body_rect;
    for (int attempt = 0; attempt < 2; ++attempt) {
      const Eigen::Vector3d x = (b.T_body_virt.translation() - a.T_body_virt.translation()).normalized();
      const Eigen::Vector3d z0 = (a.T_body_virt.rotation().col(2) + b.T_body_virt.rotation().col(2)).normalized();
      const Eigen::Vector3d z = (z0 - x * x.dot(z0)).normalized();
      const Eigen::Vector3d y = z.cross(x);
      R_body_rect << x, y, z;
      if (y.dot(ydown) >= 0) break;
      std::swap(a, b);  // Left is the camera that keeps the rectified y axis pointing down.
    }
    StereoPair p;
    p.left_camera = a.camera;
    p.right_camera = b.camera;
    p.left_yaw_rad = a.yaw;
    p.right_yaw_rad = b.yaw;
    p.width = o.width;
    p.height = o.height;
    p.projection = projection;
    p.f = 0.5 * o.width / std::tan(Deg(o.fov_deg) / 2);
    p.cx = 0.5 * (o.width - 1);
    p.cy = 0.5 * (o.height - 1);
    p.baseline_m = (b.T_body_virt.translation() - a.T_body_virt.translation()).norm();
    p.T_body_rect = SE3(R_body_rect, a.T_body_virt.translation());
    p.T_rightvirt_leftvirt = b.T_body_virt.Inverse() * a.T_body_virt;
    p.from_calibration = from_calibration;
    if (p.baseline_m < 1e-3) return FailedPreconditionError("stereo pair " + p.Name() + ": the cameras share a centre (baseline < 1 mm)");
    OMNI_RETURN_IF_ERROR(BuildMaps(rig, T_body_cam, p, R_body_rect, a, o, &p.left_remap, &p.left_valid));
    OMNI_RETURN_IF_ERROR(BuildMaps(rig, T_body_cam, p, R_body_rect, b, o, &p.right_remap, &p.right_valid));
    out.push_back(std::move(p));
  }
  return out;
}

Status Rectify(const StereoPair& pair, const cv::Mat& left_fisheye, const cv::Mat& right_fisheye, cv::Mat* left, cv::Mat* right) {
  const auto apply = [&](const RemapTable& t, const cv::Mat& fisheye, int camera, cv::Mat* out) -> Status {
    if (fisheye.type() != CV_8UC1 || fisheye.cols != t.src_width() || fisheye.rows != t.src_height()) {
      return InvalidArgumentError("stereo pair " + pair.Name() + ": camera " + std::to_string(camera) + " needs a mono8 " + std::to_string(t.src_width()) +
                                  "x" + std::to_string(t.src_height()) + " image, got " + std::to_string(fisheye.cols) + "x" + std::to_string(fisheye.rows) +
                                  " of type " + std::to_string(fisheye.type()));
    }
    out->create(t.out_height(), t.out_width(), CV_8UC1);
    t.Apply(fisheye.data, fisheye.step, out->data, out->step);
    return Status::Ok();
  };
  OMNI_RETURN_IF_ERROR(apply(pair.left_remap, left_fisheye, pair.left_camera, left));
  return apply(pair.right_remap, right_fisheye, pair.right_camera, right);
}

}  // namespace omni::depth
