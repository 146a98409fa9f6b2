// TartanCalib's refinements once a camera model exists: every corner refined again in an
// undistorted view along its ray (with a blurred X-junction fit towards the edge), and the tags the
// first detection missed looked for where the model puts them (detector.h).
#include <fmt/format.h>
#include <Eigen/Cholesky>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>

#include "omni/calibration/detector.h"
#include "omni/calibration/intrinsics.h"
#include "tag_reading.h"

namespace omni::calibration {
namespace {

struct JunctionSample {
  double x, y, v;
};

// A blurred ideal X-junction: I(p) = m + a * erf(n1.(p - c) / s) * erf(n2.(p - c) / s), the two
// edges through c with unit normals n_k = (cos t_k, sin t_k). Fitted by Levenberg-Marquardt
// (analytic derivatives) to the samples within the window, starting at *c with the edges' normal
// angles t1, t2; *c is moved only when the fit converges to a junction (contrast, blur and edge
// angles plausible) within a third of the window. The centre of a point-symmetric junction is
// that of any point-symmetric blur, so the fit is unbiased where the model's single blur is not
// the image's; on noisy views it uses every pixel of the clean neighbourhood, where a gradient
// refinement's window has to stay small.
bool FitXJunction(const std::vector<JunctionSample>& samples, double t1, double t2, double window, Eigen::Vector2d* c) {
  if (samples.size() < 20) return false;
  using Vec7 = Eigen::Matrix<double, 7, 1>;
  using Mat7 = Eigen::Matrix<double, 7, 7>;
  // x = (cx, cy, t1, t2, log s, a, m).
  Vec7 x;
  x << c->x(), c->y(), t1, t2, 0.0, 0.0, 0.0;
  const double k2_sqrt_pi = 2.0 / std::sqrt(M_PI);
  auto evaluate = [&](const Vec7& p, Mat7* H, Vec7* g) {
    const double s = std::exp(p[4]);
    const Eigen::Vector2d n1(std::cos(p[2]), std::sin(p[2])), n2(std::cos(p[3]), std::sin(p[3]));
    const Eigen::Vector2d dn1(-n1.y(), n1.x()), dn2(-n2.y(), n2.x());
    double cost = 0;
    if (H) H->setZero(), g->setZero();
    for (const JunctionSample& q : samples) {
      const Eigen::Vector2d d(q.x - p[0], q.y - p[1]);
      const double u1 = n1.dot(d) / s, u2 = n2.dot(d) / s;
      const double e1 = std::erf(u1), e2 = std::erf(u2);
      const double r = p[6] + p[5] * e1 * e2 - q.v;
      cost += r * r;
      if (!H) continue;
      const double g1 = k2_sqrt_pi * std::exp(-u1 * u1), g2 = k2_sqrt_pi * std::exp(-u2 * u2);
      Vec7 J;
      const Eigen::Vector2d dc = -p[5] / s * (g1 * e2 * n1 + e1 * g2 * n2);
      J << dc.x(), dc.y(), p[5] * g1 * e2 * dn1.dot(d) / s, p[5] * e1 * g2 * dn2.dot(d) / s, -p[5] * (g1 * e2 * u1 + e1 * g2 * u2), e1 * e2, 1.0;
      H->selfadjointView<Eigen::Lower>().rankUpdate(J);
      *g += J * r;
    }
    return cost;
  };
  // Contrast and mean first (linear in them for the starting geometry).
  {
    Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
    Eigen::Vector2d b = Eigen::Vector2d::Zero();
    const Eigen::Vector2d n1(std::cos(t1), std::sin(t1)), n2(std::cos(t2), std::sin(t2));
    for (const JunctionSample& q : samples) {
      const Eigen::Vector2d d(q.x - x[0], q.y - x[1]);
      const Eigen::Vector2d row(std::erf(n1.dot(d)) * std::erf(n2.dot(d)), 1.0);
      A += row * row.transpose();
      b += row * q.v;
    }
    const Eigen::Vector2d am = A.ldlt().solve(b);
    x[5] = am[0];
    x[6] = am[1];
  }
  Mat7 H;
  Vec7 g;
  double cost = evaluate(x, &H, &g), lambda = 1e-3;
  bool converged = false;
  for (int it = 0; it < 30 && !converged; ++it) {
    Mat7 Hl = H.selfadjointView<Eigen::Lower>();
    Hl.diagonal() *= 1 + lambda;
    const Vec7 step = -Hl.ldlt().solve(g);
    if (!step.allFinite()) return false;
    const Vec7 trial = x + step;
    const double trial_cost = evaluate(trial, nullptr, nullptr);
    if (trial_cost < cost) {
      x = trial;
      cost = evaluate(x, &H, &g);
      lambda = std::max(1e-7, lambda / 10);
      converged = step.head<2>().norm() < 1e-4;
    } else {
      lambda *= 10;
      if (lambda > 1e6) break;
    }
  }
  const double s = std::exp(x[4]), angle = std::abs(std::remainder(x[2] - x[3], M_PI));
  const Eigen::Vector2d moved = x.head<2>() - *c;
  if (!converged || moved.norm() > window / 3 || !(s > 0.1 && s < window) || angle < 0.35 || std::abs(x[5]) < 10) return false;
  *c = x.head<2>();
  return true;
}

}  // namespace

namespace {

// One corner of a tag (`quad`: the tag's four corners in Kalibr's order, pixels) refined in a
// virtual pinhole view along its ray (RefineCornersUndistorted). False where the view leaves the
// model's domain or the refinement fails.
bool RefineCornerUndistorted(const CalibrationTarget& t, const cv::Mat& gray, const CameraModel& model, const std::array<Eigen::Vector2d, 4>& quad, int k,
                             bool fit_junction, Eigen::Vector2d* out) {
  const Eigen::Vector2d c = quad[k];
  Eigen::Vector3d ray;
  if (!model.Unproject(c, &ray)) return false;
  // The virtual pinhole: z along the ray, the fisheye's larger local scale (pixels per radian).
  const Eigen::Vector3d x_axis = ray.unitOrthogonal(), y_axis = ray.cross(x_axis);
  Eigen::Matrix3d R_cam_virtual;
  R_cam_virtual << x_axis, y_axis, ray;
  double f = 0;
  for (const Eigen::Vector3d& axis : {x_axis, y_axis}) {
    Eigen::Vector2d uv;
    if (model.Project(Eigen::AngleAxisd(1e-3, axis) * ray, &uv)) f = std::max(f, (uv - c).norm() / 1e-3);
  }
  if (!(f > 0)) return false;
  // The tag's side in the virtual view sets the window: 0.8 cells either side (tried 0.8 - 1.5 on
  // rendered views: wider windows reach the tag's data bits where perspective shortens a side).
  double side = 0;
  for (int m = 0; m < 4; ++m) {
    Eigen::Vector3d a, b;
    if (!model.Unproject(quad[m], &a) || !model.Unproject(quad[(m + 1) % 4], &b)) continue;
    side += 0.25 * f * std::acos(std::clamp(a.dot(b), -1.0, 1.0));
  }
  const int win = std::clamp(static_cast<int>(std::lround(0.8 * side / 10.0)), 2, 16);
  // The junction fit's window: the corner's neighbours along the tag's two sides, in the view,
  // give the edges' directions and the cells' size there; within 1.7 cells of the corner the
  // pattern is the junction only (the tag's 2-cell black border, the 3-cell gap square, white).
  const int cells = 6 + 2 * t.tag_border_bits;
  std::array<Eigen::Vector2d, 2> along;
  bool have_edges = fit_junction;
  for (int m = 0; m < 2 && have_edges; ++m) {
    Eigen::Vector3d a;
    have_edges = model.Unproject(quad[(k + (m == 0 ? 1 : 3)) % 4], &a);
    const Eigen::Vector3d v = R_cam_virtual.transpose() * a;
    have_edges = have_edges && v.z() > 1e-3;
    if (have_edges) along[m] = f * v.head<2>() / v.z();
  }
  double fit_radius = 0;
  if (have_edges) fit_radius = std::clamp(1.7 * std::min(along[0].norm(), along[1].norm()) / cells, 2.5, 16.0);
  const int half = std::max(win + 4, static_cast<int>(std::ceil(fit_radius)) + 2), size = 2 * half + 1;
  cv::Mat mapx(size, size, CV_32FC1), mapy(size, size, CV_32FC1);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const Eigen::Vector3d rv((x - half) / f, (y - half) / f, 1.0);
      Eigen::Vector2d uv;
      if (!model.Project(R_cam_virtual * rv, &uv)) return false;
      mapx.at<float>(y, x) = static_cast<float>(uv.x());
      mapy.at<float>(y, x) = static_cast<float>(uv.y());
    }
  }
  cv::Mat patch;
  cv::remap(gray, patch, mapx, mapy, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  std::vector<cv::Point2f> p = {cv::Point2f(static_cast<float>(half), static_cast<float>(half))};
  cv::cornerSubPix(patch, p, {win, win}, {-1, -1}, cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 0.001));
  if (have_edges) {
    // Samples of the fisheye image (bilinear, not rounded to grey levels) on the view's pixels.
    std::vector<JunctionSample> samples;
    const double r2 = fit_radius * fit_radius;
    for (int y = 0; y < size; ++y) {
      for (int x = 0; x < size; ++x) {
        const double dx = x - p[0].x, dy = y - p[0].y;
        if (dx * dx + dy * dy > r2) continue;
        const double v = internal::Bilinear(gray, mapx.at<float>(y, x), mapy.at<float>(y, x));
        if (v >= 0) samples.push_back({static_cast<double>(x), static_cast<double>(y), v});
      }
    }
    Eigen::Vector2d fitted(p[0].x, p[0].y);
    auto normal_angle = [](const Eigen::Vector2d& d) { return std::atan2(d.x(), -d.y()); };
    if (FitXJunction(samples, normal_angle(along[0]), normal_angle(along[1]), fit_radius, &fitted)) {
      p[0] = cv::Point2f(static_cast<float>(fitted.x()), static_cast<float>(fitted.y()));
    }
  }
  const Eigen::Vector3d rv((p[0].x - half) / f, (p[0].y - half) / f, 1.0);
  return model.Project(R_cam_virtual * rv, out);
}

// The tag's four corners (Kalibr's order) in the observation, by their indices there.
bool TagInObservation(const CalibrationTarget& t, const std::map<int, size_t>& index, int tag, std::array<size_t, 4>* at) {
  const std::array<int, 4> ids = t.TagCorners(tag);
  for (int k = 0; k < 4; ++k) {
    auto it = index.find(ids[k]);
    if (it == index.end()) return false;
    (*at)[k] = it->second;
  }
  return true;
}

}  // namespace

TargetObservation RefineCornersUndistorted(const CalibrationTarget& t, const cv::Mat& gray, const TargetObservation& obs, const CameraModel& model,
                                           double max_move_px, bool fit_junction) {
  TargetObservation out = obs;
  if (t.type != TargetType::kAprilGrid || gray.empty()) return out;
  std::map<int, size_t> index;
  for (size_t i = 0; i < obs.ids.size(); ++i) index[obs.ids[i]] = i;
  std::vector<bool> drop(obs.ids.size(), false);
  for (int tag = 0; tag < t.NumTags(); ++tag) {
    std::array<size_t, 4> at;
    if (!TagInObservation(t, index, tag, &at)) continue;
    std::array<Eigen::Vector2d, 4> quad;
    for (int k = 0; k < 4; ++k) quad[k] = obs.corners[at[k]];
    for (int k = 0; k < 4; ++k) {
      Eigen::Vector2d uv;
      if (!RefineCornerUndistorted(t, gray, model, quad, k, fit_junction, &uv)) continue;
      if ((uv - quad[k]).norm() <= max_move_px) {
        out.corners[at[k]] = uv;
      } else {
        drop[at[k]] = true;
      }
    }
  }
  if (std::find(drop.begin(), drop.end(), true) == drop.end()) return out;
  return out.Filtered([&](size_t i) { return !drop[i]; });
}

TargetObservation DetectTagsThroughModel(const CalibrationTarget& t, const cv::Mat& gray, const TargetObservation& obs, const CameraModel& model,
                                         const DetectorOptions& o, int* added) {
  if (added) *added = 0;
  if (t.type != TargetType::kAprilGrid || gray.empty() || obs.tags < 3) return obs;
  double rms = 0;
  Result<SE3> pose = EstimateTargetPose(t, obs, model, &rms);
  if (!pose.ok() || rms > 1.0) return obs;
  std::map<int, size_t> index;
  for (size_t i = 0; i < obs.ids.size(); ++i) index[obs.ids[i]] = i;
  const cv::Ptr<cv::aruco::Dictionary> dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_APRILTAG_36h11);
  const int cells = 6 + 2 * t.tag_border_bits;
  std::vector<std::pair<int, Eigen::Vector2d>> found;
  int new_tags = 0;
  for (int tag = 0; tag < t.NumTags(); ++tag) {
    std::array<size_t, 4> at;
    if (TagInObservation(t, index, tag, &at)) continue;
    const std::array<int, 4> ids = t.TagCorners(tag);
    std::array<Eigen::Vector2d, 4> predicted;
    bool in = true;
    for (int k = 0; k < 4 && in; ++k) {
      const Eigen::Vector3d p = *pose * t.Point(ids[k]);
      in = p.z() > 0 && model.Project(p, &predicted[k]) && model.InImage(predicted[k], 4);
    }
    if (!in) continue;
    // Tags a cell of which spans under 1.5 pixels are not read.
    double cell = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 4; ++k) cell = std::min(cell, (predicted[(k + 1) % 4] - predicted[k]).norm() / cells);
    if (cell < 1.5) continue;
    std::array<Eigen::Vector2d, 4> refined;
    for (int k = 0; k < 4 && in; ++k)
      in = RefineCornerUndistorted(t, gray, model, predicted, k, true, &refined[k]) && (refined[k] - predicted[k]).norm() < 0.5 * cell;
    if (!in) continue;
    internal::Quad kalibr;
    for (int k = 0; k < 4; ++k) kalibr[k] = cv::Point2f(static_cast<float>(refined[k].x()), static_cast<float>(refined[k].y()));
    if (!internal::Verify(gray, internal::ToMarkerOrder(kalibr), *dict, t.tag_border_bits, o, tag, 4)) continue;
    for (int k = 0; k < 4; ++k) found.emplace_back(ids[k], refined[k]);
    ++new_tags;
  }
  if (added) *added = new_tags;
  if (new_tags == 0) return obs;
  TargetObservation out = obs;
  for (size_t i = 0; i < obs.ids.size(); ++i) found.emplace_back(obs.ids[i], obs.corners[i]);
  internal::SetCorners(std::move(found), &out);
  out.tags += new_tags;
  return out;
}

}  // namespace omni::calibration
