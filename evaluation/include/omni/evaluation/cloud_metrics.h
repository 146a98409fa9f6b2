#pragma once
// Point-cloud accuracy of an estimated cloud against a reference (LiDAR or the simulator's ground
// truth): optional crop and ICP refinement, nearest-neighbour distances both ways, and the signed
// point-to-plane bias along the reference's normals.
//
//   accuracy     distance from each estimated point to its nearest reference point (points farther
//                than max_dist_m are outliers: counted, not in the statistics)
//   completeness share of reference points with an estimated point within threshold_m
//   bias         signed distance of each estimated point to the plane of its nearest reference
//                point (normal from the reference's k nearest neighbours, oriented towards the
//                sensor origin), so a cloud consistently in front of the surface has bias < 0... see
//                the sign convention below.
//
// Sign convention: bias > 0 when the estimate lies on the side of the surface the normal points to
// (the free-space side, towards the sensor at the origin of the reference frame).

#include <Eigen/Core>

#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/evaluation/trajectory_metrics.h"
#include "omni/formats/pointcloud_io.h"

namespace omni::evaluation {

struct CloudEvalOptions {
  double max_range_m = 0.0;  // Crop both clouds to this distance from the origin (0: off).
  bool use_box = false;      // Crop both clouds to [box_min, box_max].
  Eigen::Vector3d box_min = Eigen::Vector3d::Constant(-1e9);
  Eigen::Vector3d box_max = Eigen::Vector3d::Constant(1e9);
  bool icp = false;  // Refine the estimate onto the reference with ICP (PCL) first.
  int icp_max_iterations = 50;
  double icp_max_correspondence_m = 0.5;
  double max_dist_m = 1.0;         // Estimated points farther from the reference are outliers.
  double threshold_m = 0.05;       // Completeness threshold.
  int normal_neighbours = 20;      // k for the reference normals.
  std::string ref_path, est_path;  // For the record.
  // How the estimate was brought into the reference's frame before the evaluation, for the record
  // ("none", or the --align-with file and its method); the warnings that came with it.
  std::string alignment = "none";
  std::vector<std::string> warnings;
  Status Validate() const;
};

// Where fewer than kMinNearFraction of the estimated points lie within kNearFactor x threshold of
// the reference, the clouds are most likely in different frames (a cloud fused with VIO poses is in
// the VIO's world, the reference in the motion capture's), and the result says so in its warnings.
inline constexpr double kNearFactor = 2.0;
inline constexpr double kMinNearFraction = 0.3;

struct CloudEvalResult {
  CloudEvalOptions options;
  size_t n_ref = 0, n_est = 0;  // After cropping.
  size_t outliers = 0;          // Estimated points beyond max_dist_m.
  Eigen::Matrix4d T_icp = Eigen::Matrix4d::Identity();
  bool icp_converged = false;
  ErrorStatistics accuracy;  // Metres.
  double accuracy_p90 = 0, accuracy_p95 = 0, accuracy_p99 = 0;
  double completeness = 0;         // [0, 1].
  ErrorStatistics bias;            // Signed metres (min/max signed; rmse of the signed values).
  double near_fraction = 0;        // Estimated points within kNearFactor x threshold of the reference.
  std::vector<double> est_errors;  // Per estimated point (NaN for outliers), for the coloured cloud.
  formats::PointCloud est;         // The cropped (and ICP-moved) estimate.

  std::string ToJson() const;
  std::string ToText() const;
  std::string ToHtml() const;
  // The estimate coloured by its accuracy error (blue 0 .. red >= 2 x threshold; grey outliers),
  // with the error as a scalar field, for CloudCompare.
  formats::PointCloud ColoredByError() const;
};

// Maps a cloud by a trajectory alignment: p' = R (s p) + t, normals rotated (a cloud made with
// VIO poses into the reference's frame).
void ApplyAlignment(const AlignmentResult& alignment, formats::PointCloud* cloud);

Result<CloudEvalResult> EvaluateCloud(const formats::PointCloud& ref, const formats::PointCloud& est, const CloudEvalOptions& options);

}  // namespace omni::evaluation
