#pragma once
// Trajectory files: TUM (t x y z qx qy qz qw, seconds), the EuRoC/ASL ground-truth CSV
// (#timestamp [ns], p_RS_R_xyz, q_RS_wxyz, ...), and motion-capture CSV (OptiTrack Motive export
// with rigid bodies, or plain t,x,y,z,qx,qy,qz,qw). Timestamps are read exactly (no pass through
// double); poses are T_world_body; bad rows are errors naming the file and line.

#include <optional>
#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/formats/log.h"

namespace omni::formats {

// Every reader requires unit quaternions (within 1e-3; they are then normalized) and strictly
// increasing stamps; this is the stamp check. `lines` gives the source line of each pose.
Status ValidateTrajectory(const std::string& name, std::vector<StampedPose>* poses, const std::vector<int>& lines);

Result<std::vector<StampedPose>> ReadTumTrajectory(const std::string& path);
// Full precision: stamps with 9 decimals (exact), positions and quaternions with 17 digits.
std::string ToTumText(const std::vector<StampedPose>& poses);
Status WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses);

// The EuRoC ground-truth CSV (8 or more columns; velocities and biases are ignored).
Result<std::vector<StampedPose>> ReadEurocGroundTruth(const std::string& path);
// Writes the 8 pose columns of the EuRoC ground-truth layout.
Status WriteEurocGroundTruth(const std::string& path, const std::vector<StampedPose>& poses);

struct MocapCsvOptions {
  std::string rigid_body;  // Motive: which rigid body ("" = the first one).
};
// Motive CSV (detected by its "Format Version" first line; length units from its header, frames
// where the body is not tracked are skipped) or plain t,x,y,z,qx,qy,qz,qw (seconds, metres).
Result<std::vector<StampedPose>> ReadMocapCsv(const std::string& path, const MocapCsvOptions& options = {});

// Reads any of the above by content: Motive, EuRoC CSV (comma-separated, integer ns stamps),
// TUM (whitespace-separated).
Result<std::vector<StampedPose>> ReadTrajectory(const std::string& path);

// The pose at t_ns, interpolated (SE3 geodesic) between the two poses around it in a trajectory
// sorted by time; nullopt outside the trajectory or where the poses around t are more than
// max_gap_ns apart (a tracking gap is not bridged).
std::optional<SE3> InterpolatePose(const std::vector<StampedPose>& trajectory, int64_t t_ns,
                                   int64_t max_gap_ns = 100'000'000);

}  // namespace omni::formats
