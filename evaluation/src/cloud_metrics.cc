#include "omni/evaluation/cloud_metrics.h"

#include <fmt/format.h>
#include <pcl/features/normal_3d.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "omni/evaluation/svg.h"

namespace omni::evaluation {

Status CloudEvalOptions::Validate() const {
  if (max_range_m < 0) return InvalidArgumentError("max_range_m must be >= 0");
  if (!(max_dist_m > 0)) return InvalidArgumentError("max_dist_m must be positive");
  if (!(threshold_m > 0)) return InvalidArgumentError("threshold_m must be positive");
  if (normal_neighbours < 3) return InvalidArgumentError("normal_neighbours must be >= 3");
  if (icp && (icp_max_iterations < 1 || !(icp_max_correspondence_m > 0))) {
    return InvalidArgumentError("ICP needs max_iterations >= 1 and a positive correspondence distance");
  }
  return Status::Ok();
}

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

Cloud::Ptr Crop(const formats::PointCloud& in, const CloudEvalOptions& o) {
  Cloud::Ptr out(new Cloud);
  out->reserve(in.size());
  for (const Eigen::Vector3f& p : in.points) {
    const double x = p.x(), y = p.y(), z = p.z();
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) continue;
    if (o.max_range_m > 0 && x * x + y * y + z * z > o.max_range_m * o.max_range_m) continue;
    if (o.use_box && (x < o.box_min.x() || y < o.box_min.y() || z < o.box_min.z() || x > o.box_max.x() || y > o.box_max.y() || z > o.box_max.z())) {
      continue;
    }
    out->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  }
  return out;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(std::ceil(q * v.size())) - (q > 0 ? 1 : 0));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

}  // namespace

void ApplyAlignment(const AlignmentResult& a, formats::PointCloud* cloud) {
  const Eigen::Matrix3f R = a.T_ref_est.rotation().cast<float>();
  const Eigen::Matrix3f sR = static_cast<float>(a.scale) * R;
  const Eigen::Vector3f t = a.T_ref_est.translation().cast<float>();
  for (auto& p : cloud->points) p = sR * p + t;
  for (auto& n : cloud->normals) n = (R * n).normalized();
}

namespace {

// Point-to-plane ICP (both clouds with normals): on the planar surfaces of indoor scenes it
// converges in a few iterations where point-to-point ICP slides slowly along the planes. The
// estimate moved onto the reference; *r receives whether it converged and its transform.
Cloud::Ptr AlignByIcp(const Cloud::Ptr& ref, const Cloud::Ptr& est, const CloudEvalOptions& o, CloudEvalResult* r) {
  auto with_normals = [&](const Cloud::Ptr& c) {
    pcl::PointCloud<pcl::PointNormal>::Ptr out(new pcl::PointCloud<pcl::PointNormal>);
    pcl::NormalEstimation<pcl::PointXYZ, pcl::PointNormal> ne;
    ne.setInputCloud(c);
    ne.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
    ne.setKSearch(o.normal_neighbours);
    ne.compute(*out);
    for (size_t i = 0; i < c->size(); ++i) {
      (*out)[i].x = (*c)[i].x;
      (*out)[i].y = (*c)[i].y;
      (*out)[i].z = (*c)[i].z;
    }
    return out;
  };
  pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;
  icp.setInputSource(with_normals(est));
  icp.setInputTarget(with_normals(ref));
  icp.setMaximumIterations(o.icp_max_iterations);
  icp.setMaxCorrespondenceDistance(o.icp_max_correspondence_m);
  icp.setTransformationEpsilon(1e-12);
  icp.setEuclideanFitnessEpsilon(1e-12);
  pcl::PointCloud<pcl::PointNormal> aligned;
  icp.align(aligned);
  r->icp_converged = icp.hasConverged();
  r->T_icp = icp.getFinalTransformation().cast<double>();
  Cloud::Ptr moved(new Cloud);
  const Eigen::Matrix4f T = icp.getFinalTransformation();
  for (const pcl::PointXYZ& p : *est) {
    const Eigen::Vector4f q = T * Eigen::Vector4f(p.x, p.y, p.z, 1.0f);
    moved->push_back(pcl::PointXYZ(q.x(), q.y(), q.z()));
  }
  return moved;
}

// Reference normals from k neighbours, oriented towards the origin (the sensor).
pcl::PointCloud<pcl::Normal> ReferenceNormals(const Cloud::Ptr& ref, int neighbours) {
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(ref);
  pcl::search::KdTree<pcl::PointXYZ>::Ptr search(new pcl::search::KdTree<pcl::PointXYZ>);
  ne.setSearchMethod(search);
  ne.setKSearch(neighbours);
  ne.setViewPoint(0, 0, 0);
  pcl::PointCloud<pcl::Normal> normals;
  ne.compute(normals);
  return normals;
}

// Each estimated point's distance to its nearest reference point (accuracy; beyond max_dist_m an
// outlier) and its signed distance along that point's normal (bias).
void NearestErrors(const Cloud::Ptr& ref, const Cloud::Ptr& est, const CloudEvalOptions& o, std::vector<double>* acc, std::vector<double>* bias,
                   CloudEvalResult* r) {
  pcl::KdTreeFLANN<pcl::PointXYZ> ref_tree;
  ref_tree.setInputCloud(ref);
  const pcl::PointCloud<pcl::Normal> normals = ReferenceNormals(ref, o.normal_neighbours);
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  r->est_errors.assign(est->size(), std::nan(""));
  r->est.points.reserve(est->size());
  for (size_t i = 0; i < est->size(); ++i) {
    const pcl::PointXYZ& p = (*est)[i];
    r->est.points.emplace_back(p.x, p.y, p.z);
    if (ref_tree.nearestKSearch(p, 1, idx, d2) < 1) continue;
    const double d = std::sqrt(static_cast<double>(d2[0]));
    if (d > o.max_dist_m) {
      ++r->outliers;
      continue;
    }
    r->est_errors[i] = d;
    acc->push_back(d);
    const pcl::Normal& n = normals[idx[0]];
    if (std::isfinite(n.normal_x)) {
      const pcl::PointXYZ& q = (*ref)[idx[0]];
      bias->push_back(n.normal_x * (p.x - q.x) + n.normal_y * (p.y - q.y) + n.normal_z * (p.z - q.z));
    }
  }
}

// The share of reference points with an estimated point within threshold_m.
double Completeness(const Cloud::Ptr& ref, const Cloud::Ptr& est, double threshold_m) {
  pcl::KdTreeFLANN<pcl::PointXYZ> est_tree;
  est_tree.setInputCloud(est);
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  size_t covered = 0;
  for (const pcl::PointXYZ& q : *ref) {
    if (est_tree.nearestKSearch(q, 1, idx, d2) > 0 && std::sqrt(static_cast<double>(d2[0])) <= threshold_m) ++covered;
  }
  return static_cast<double>(covered) / ref->size();
}

}  // namespace

Result<CloudEvalResult> EvaluateCloud(const formats::PointCloud& ref_in, const formats::PointCloud& est_in, const CloudEvalOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  CloudEvalResult r;
  r.options = o;
  Cloud::Ptr ref = Crop(ref_in, o);
  Cloud::Ptr est = Crop(est_in, o);
  if (ref->size() < static_cast<size_t>(o.normal_neighbours)) {
    return InvalidArgumentError(fmt::format("reference has {} points after cropping (needs at least {})", ref->size(), o.normal_neighbours));
  }
  if (est->empty()) return InvalidArgumentError("estimate has no points after cropping");
  if (o.icp) est = AlignByIcp(ref, est, o, &r);
  r.n_ref = ref->size();
  r.n_est = est->size();
  std::vector<double> acc, bias;
  NearestErrors(ref, est, o, &acc, &bias, &r);
  size_t near = 0;
  for (double d : acc) near += d <= kNearFactor * o.threshold_m;
  r.near_fraction = static_cast<double>(near) / est->size();
  if (r.near_fraction < kMinNearFraction) {
    r.options.warnings.push_back(
        fmt::format("only {:.1f}% of the estimated points lie within {} m of the reference ({} beyond {} m): the clouds are probably in "
                    "different frames{}. A cloud fused with VIO poses is in the VIO's world frame: evaluate the trajectory first "
                    "(omni eval ate --ref GT --est VIO.tum --align posyaw --json ate.json) and pass --align-with ate.json; for a small "
                    "offset, --icp. (Or the estimate is very poor: look at --colored.)",
                    100 * r.near_fraction, kNearFactor * o.threshold_m, r.outliers, o.max_dist_m,
                    o.alignment == "none" ? " (no alignment was applied)" : " (even after " + o.alignment + ")"));
  }
  r.accuracy = ComputeStatistics(acc);
  r.accuracy_p90 = Percentile(acc, 0.90);
  r.accuracy_p95 = Percentile(acc, 0.95);
  r.accuracy_p99 = Percentile(acc, 0.99);
  r.bias = ComputeStatistics(bias);

  r.completeness = Completeness(ref, est, o.threshold_m);
  return r;
}

namespace {

std::array<uint8_t, 3> ErrorColor(double e, double scale) {
  if (!std::isfinite(e)) return {128, 128, 128};
  const double t = std::clamp(e / scale, 0.0, 1.0);
  // Blue -> cyan -> yellow -> red.
  const double r = std::clamp(2 * t - 0.5, 0.0, 1.0), g = std::clamp(t < 0.5 ? 2 * t : 2 - 2 * t + 0.5, 0.0, 1.0), b = std::clamp(1 - 2 * t, 0.0, 1.0);
  return {static_cast<uint8_t>(255 * r), static_cast<uint8_t>(255 * g), static_cast<uint8_t>(255 * b)};
}

nlohmann::ordered_json Stats(const ErrorStatistics& s) {
  return {{"rmse", s.rmse}, {"mean", s.mean}, {"median", s.median}, {"std", s.std}, {"min", s.min}, {"max", s.max}, {"sse", s.sse}, {"n", s.n}};
}

}  // namespace

formats::PointCloud CloudEvalResult::ColoredByError() const {
  formats::PointCloud c = est;
  c.scalar_name = "error_m";
  for (double e : est_errors) {
    c.colors.push_back(ErrorColor(e, 2 * options.threshold_m));
    c.scalars.push_back(static_cast<float>(e));
  }
  return c;
}

std::string CloudEvalResult::ToJson() const {
  nlohmann::ordered_json j;
  j["kind"] = "cloud";
  j["ref"] = options.ref_path;
  j["est"] = options.est_path;
  j["alignment"] = options.alignment;
  j["n_ref"] = n_ref;
  j["n_est"] = n_est;
  j["outliers"] = outliers;
  j["max_dist_m"] = options.max_dist_m;
  j["threshold_m"] = options.threshold_m;
  j["max_range_m"] = options.max_range_m;
  j["icp"] = options.icp;
  j["icp_converged"] = icp_converged;
  j["T_icp"] = nlohmann::ordered_json::array();
  for (int i = 0; i < 4; ++i) j["T_icp"].push_back({T_icp(i, 0), T_icp(i, 1), T_icp(i, 2), T_icp(i, 3)});
  j["accuracy"] = Stats(accuracy);
  j["accuracy"]["p90"] = accuracy_p90;
  j["accuracy"]["p95"] = accuracy_p95;
  j["accuracy"]["p99"] = accuracy_p99;
  j["completeness"] = {{"threshold_m", options.threshold_m}, {"fraction", completeness}};
  j["bias"] = Stats(bias);
  j["near_fraction"] = near_fraction;
  j["warnings"] = options.warnings;
  return j.dump(2) + "\n";
}

std::string CloudEvalResult::ToText() const {
  std::string s = fmt::format("cloud: estimate {} against reference {}, alignment: {}\n", options.est_path, options.ref_path, options.alignment);
  s += fmt::format(
      "cloud: {} estimated points ({} outliers beyond {} m) vs {} reference points{}\n"
      "  accuracy  mean {:.4f} m  median {:.4f}  rmse {:.4f}  p90 {:.4f}  p95 {:.4f}  p99 {:.4f}\n"
      "  completeness {:.1f}% of the reference within {} m\n"
      "  bias (signed, along reference normals) mean {:+.4f} m  median {:+.4f}  std {:.4f}\n",
      n_est, outliers, options.max_dist_m, n_ref, options.icp ? (icp_converged ? " (after ICP)" : " (ICP did not converge)") : "", accuracy.mean,
      accuracy.median, accuracy.rmse, accuracy_p90, accuracy_p95, accuracy_p99, 100 * completeness, options.threshold_m, bias.mean, bias.median, bias.std);
  for (const std::string& w : options.warnings) s += "  warning: " + w + "\n";
  return s;
}

std::string CloudEvalResult::ToHtml() const {
  std::vector<double> finite;
  for (double e : est_errors) {
    if (std::isfinite(e)) finite.push_back(e);
  }
  // Top view coloured by error in five classes (decimated to at most 20000 points).
  const char* colors[] = {"#2b59c3", "#2bb3c3", "#9ccc3d", "#f0b429", "#d9480f"};
  std::vector<Series> classes(5);
  const double scale = 2 * options.threshold_m;
  for (int k = 0; k < 5; ++k) {
    classes[k] = Series{fmt::format("{:.3f}-{:.3f} m{}", k * scale / 5, (k + 1) * scale / 5, k == 4 ? "+" : ""), colors[k], {}, {}, true};
  }
  const size_t step = std::max<size_t>(1, est.points.size() / 20000);
  for (size_t i = 0; i < est.points.size(); i += step) {
    if (!std::isfinite(est_errors[i])) continue;
    const int k = std::min(4, static_cast<int>(est_errors[i] / scale * 5));
    classes[k].x.push_back(est.points[i].x());
    classes[k].y.push_back(est.points[i].y());
  }
  std::string html =
      "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>OmniKit cloud evaluation</title><style>"
      "body{font-family:sans-serif;max-width:1340px;margin:24px auto}</style></head><body>\n<h1>Cloud evaluation</h1>\n";
  html += "<pre>" + HtmlEscape(ToText()) + "</pre>\n";
  html += "<div>" + HistogramSvg(finite, 50, PlotOptions{640, 300, "Accuracy: distance to the reference", "error [m]", "points"}) + "</div>\n";
  html += "<div>" + LinePlotSvg(classes, PlotOptions{640, 560, "Top view coloured by error", "x [m]", "y [m]", true}) + "</div>\n";
  return html + "</body></html>\n";
}

}  // namespace omni::evaluation
