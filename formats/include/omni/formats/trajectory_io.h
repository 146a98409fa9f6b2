#pragma once
// Trajectory files: TUM (t x y z qx qy qz qw, seconds), the EuRoC/ASL ground-truth CSV
// (#timestamp [ns], p_RS_R_xyz, q_RS_wxyz, ...), KITTI pose files (12 numbers a line: the first three
// rows of T_world_body; stamps from an optional times file), and motion-capture CSV (OptiTrack
// Motive export with rigid bodies, or plain t,x,y,z,qx,qy,qz,qw). Timestamps are read exactly in
// any notation other tools write (plain decimals, exponent notation as numpy's savetxt, a leading
// '+'): digits and exponent as integers, no pass through double. Poses are T_world_body; bad rows
// are errors naming the file and line.
//
// Order: as evo, a file is kept as it is. Repeated stamps (real ground truth repeats one now and
// then) and stamps before the previous one are counted in TrajectoryFileInfo, not refused; a
// consumer that interpolates calls SortByStamp first.

#include <optional>
#include <string>
#include <vector>

#include "omni/core/status.h"
#include "omni/formats/log.h"

namespace omni::formats {

// What a reader saw besides the poses; its Warnings() go into summaries and result JSONs.
struct TrajectoryFileInfo {
  std::string format;              // "tum", "euroc", "kitti", "mocap", "motive", "log".
  size_t repeated_stamps = 0;      // Poses whose stamp equals the previous pose's.
  size_t out_of_order_stamps = 0;  // Poses whose stamp is before the previous pose's.
  size_t unnormalized_quaternions = 0;  // |q| off 1 by more than 1e-3 (normalized, as evo does).
  int stamp_decimals = 9;          // Fewest decimals of a second any stamp carries (9 = exact ns).
  bool stamped = true;             // False: KITTI without times; stamps are the pose index in seconds.
  // One sentence per finding, each naming `name` ("" when there is nothing to say).
  std::vector<std::string> Warnings(const std::string& name) const;
};

// Counts repeated and out-of-order stamps into `info` (may be null). Fails only on an empty
// trajectory. `lines` gives the source line of each pose (for the first out-of-order one).
Status ValidateTrajectory(const std::string& name, std::vector<StampedPose>* poses, const std::vector<int>& lines,
                          TrajectoryFileInfo* info = nullptr);

// Stable sort by stamp, keeping the first pose of each repeated stamp; returns how many were
// dropped. For consumers that interpolate (InterpolatePose needs increasing stamps).
size_t SortByStamp(std::vector<StampedPose>* poses);

Result<std::vector<StampedPose>> ReadTumTrajectory(const std::string& path, TrajectoryFileInfo* info = nullptr);
// Full precision: stamps with 9 decimals (exact), positions and quaternions with 17 digits.
std::string ToTumText(const std::vector<StampedPose>& poses);
Status WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses);

// The EuRoC ground-truth CSV (8 or more columns; velocities and biases are ignored).
Result<std::vector<StampedPose>> ReadEurocGroundTruth(const std::string& path, TrajectoryFileInfo* info = nullptr);
// Writes the 8 pose columns of the EuRoC ground-truth layout.
Status WriteEurocGroundTruth(const std::string& path, const std::vector<StampedPose>& poses);

struct MocapCsvOptions {
  std::string rigid_body;  // Motive: which rigid body ("" = the first one).
};
// Motive CSV (detected by its "Format Version" first line; length units from its header, frames
// where the body is not tracked are skipped) or plain t,x,y,z,qx,qy,qz,qw (seconds, metres).
Result<std::vector<StampedPose>> ReadMocapCsv(const std::string& path, const MocapCsvOptions& options = {},
                                              TrajectoryFileInfo* info = nullptr);

// KITTI odometry poses: 12 numbers a line (r11 r12 r13 tx r21 ... tz, row-major 3x4), no stamps.
// `times_path` (optional, KITTI's times.txt: one stamp in seconds a line, as many lines as poses)
// gives the stamps; without it pose i is stamped i seconds (info->stamped = false), so two KITTI
// files associate by index as in evo's kitti mode. Rotations are projected onto SO(3).
Result<std::vector<StampedPose>> ReadKittiPoses(const std::string& path, const std::string& times_path = "",
                                                TrajectoryFileInfo* info = nullptr);
// The 12 numbers a line (full precision), and the stamps as a times file when `times_path` is set.
Status WriteKittiPoses(const std::string& path, const std::vector<StampedPose>& poses, const std::string& times_path = "");

// Reads any of the above by content: Motive, EuRoC CSV (comma-separated, ns stamps), KITTI
// (12 columns), TUM (whitespace-separated 8 columns), plain mocap CSV (comma-separated 8 columns).
// `kitti_times` is the times file for a KITTI file (ignored for the others).
Result<std::vector<StampedPose>> ReadTrajectory(const std::string& path, TrajectoryFileInfo* info = nullptr,
                                                const std::string& kitti_times = "");

// The pose at t_ns, interpolated (SE3 geodesic) between the two poses around it in a trajectory
// sorted by time; nullopt outside the trajectory or where the poses around t are more than
// max_gap_ns apart (a tracking gap is not bridged).
std::optional<SE3> InterpolatePose(const std::vector<StampedPose>& trajectory, int64_t t_ns,
                                   int64_t max_gap_ns = 100'000'000);

}  // namespace omni::formats
