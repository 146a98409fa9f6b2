#pragma once
// Trajectory accuracy with the definitions of `evo` (github.com/MichaelGrupp/evo), so that numbers
// equal those of evo_ape / evo_rpe with the corresponding flags:
//
//   OmniKit                                   evo
//   --t-max-diff S, --t-offset S              --t_max_diff S, --t_offset S
//   --align none | se3 | sim3                 (none) | --align | --align --correct_scale
//   --align origin                            --align_origin
//   --align posyaw                            (not in evo: 4-DoF position + yaw, as rpg_trajectory_evaluation)
//   --n-to-align N                            --n_to_align N
//   APE translation / rotation / full         --pose_relation trans_part / angle_deg / full
//   RPE --delta D --delta-unit frames|m|s     --delta D --delta_unit f|m|s (all_pairs off)
//
// Poses are T_world_body; the estimate is aligned onto the reference.

#include <string>
#include <vector>

#include "omni/core/se3.h"
#include "omni/core/status.h"
#include "omni/formats/log.h"

namespace omni::evaluation {

using formats::StampedPose;

struct AssociationOptions {
  double max_diff_s = 0.01;  // Largest stamp difference of a pair.
  double offset_s = 0.0;     // Added to the estimate's stamps before matching.
};

struct Association {
  std::vector<StampedPose> ref;  // Pairs, in the order of the shorter trajectory.
  std::vector<StampedPose> est;
};

// evo's rule: for each stamp of the trajectory with fewer poses (in its file order), the nearest
// stamp of the other (after the offset; of equally near ones, the first in file order); the pair is
// kept when they differ by at most max_diff. A pose of the longer trajectory may be used twice.
// Neither needs sorted or unique stamps. Fails when no pair is found (naming the two time ranges).
Result<Association> Associate(const std::vector<StampedPose>& ref, const std::vector<StampedPose>& est, const AssociationOptions& options);

enum class Alignment { kNone, kSE3, kSim3, kPosYaw, kOrigin };
const char* ToString(Alignment a);
Result<Alignment> AlignmentFromString(std::string_view name);

struct AlignmentResult {
  SE3 T_ref_est;  // Applied after the scale: p_ref = R (s p_est) + t.
  double scale = 1.0;
};

// Umeyama (1991) on the first n pairs (n <= 0: all), estimate onto reference; kPosYaw keeps gravity
// (rotation about z only); kOrigin maps the first estimated pose onto the first reference pose.
Result<AlignmentResult> Align(const Association& a, Alignment method, int n_to_align = -1);
// The estimate after the alignment (each pose: position scaled, then T_ref_est applied).
std::vector<StampedPose> ApplyAlignment(const std::vector<StampedPose>& est, const AlignmentResult& alignment);
void ApplyAlignmentTo(std::vector<StampedPose>* est, const AlignmentResult& alignment);  // In place.

// How well an alignment is determined by the positions it was fitted on (se3 and sim3 take their
// whole rotation from the positions; posyaw only the yaw). A rotation by a small angle a about an
// axis through the centroid moves the positions by a * (their RMS distance from that axis): where
// that distance (the lever) is short, residuals of a few millimetres turn the alignment by degrees
// (a short straight or hovering flight, a path along a line). `sensitivity_deg` is the largest
// turn the fit's residual RMSE could account for, rmse / lever; `tilt_deg` the angle between the
// alignment's rotation of the estimate's z axis and the reference's (how far se3 / sim3 tilted a
// VIO estimate whose gravity direction is already right: posyaw keeps it, 0 there). IllConditioned():
// the residual could turn it by over `max_deg` and the reason is the geometry (a lever under 0.25 m,
// or under a quarter of the path's extent: a line), not merely a large error on a good path.
inline constexpr double kShortLeverM = 0.25;
struct AlignmentCheck {
  double lever_m = 0;
  double extent_m = 0;                                   // The positions' RMS distance from their centroid (sqrt of the covariance's trace).
  Eigen::Vector3d weak_axis = Eigen::Vector3d::UnitX();  // The rotation axis of the shortest lever (reference frame).
  double sensitivity_deg = 0;
  double tilt_deg = 0;
  bool IllConditioned(double max_deg) const { return sensitivity_deg > max_deg && (lever_m < kShortLeverM || lever_m < 0.25 * extent_m); }
};
// `aligned` holds the reference and the already aligned estimate; rmse_m is the translation RMSE
// after the alignment; n_to_align as for Align().
AlignmentCheck CheckAlignment(const Association& aligned, Alignment method, const AlignmentResult& alignment, double rmse_m, int n_to_align = -1);

struct ErrorStatistics {
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0, sse = 0;
  size_t n = 0;
};
// std is the population standard deviation, as numpy and evo compute it.
ErrorStatistics ComputeStatistics(const std::vector<double>& errors);

struct TrajectoryErrors {
  std::vector<int64_t> t_ns;  // Stamp of each error (the reference's; for RPE the pair's end).
  std::vector<double> translation_m;
  std::vector<double> rotation_deg;
  std::vector<double> full;  // |E - I| (Frobenius).
};

// APE: E_i = Q_i^-1 P_i with Q the reference and P the aligned estimate.
TrajectoryErrors ComputeApe(const Association& aligned);

enum class DeltaUnit { kFrames, kMeters, kSeconds };
const char* ToString(DeltaUnit u);
Result<DeltaUnit> DeltaUnitFromString(std::string_view name);

// The (i, j) pairs of RPE: every `delta` frames; in metres, a new index each time the path
// travelled along the estimate since the last index reaches delta (evo's filter_pairs_by_path);
// in seconds, the same with elapsed time.
Result<std::vector<std::pair<size_t, size_t>>> RpePairs(const std::vector<StampedPose>& est, double delta, DeltaUnit unit);
// RPE: E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j).
TrajectoryErrors ComputeRpe(const Association& aligned, const std::vector<std::pair<size_t, size_t>>& pairs);

// Path length of a trajectory (sum of the distances between consecutive positions).
double PathLength(const std::vector<StampedPose>& poses);

struct DriftSegment {
  double length_m = 0;  // Segment length along the reference.
  size_t count = 0;
  double mean_percent = 0;  // Translation error of the segment's relative pose / length * 100.
  double rmse_percent = 0;
};
// Relative error over travelled-distance segments (KITTI / rpg style): for each start pose and each
// length, the first pose at least that far along the reference.
std::vector<DriftSegment> ComputeDrift(const Association& aligned, const std::vector<double>& lengths_m);

}  // namespace omni::evaluation
