#pragma once
// Feature tracks as a sensor_msgs/PointCloud2, one message per frame set: per observation its
// unit bearing in the camera frame (x, y, z), its raw-image pixel (u, v), the feature's id, its
// age in frames and the camera. omni vio writes what it tracked (/vio/tracks); omni sim can write
// the exact observations of scene points (/sim/tracks), which omni vio --oracle-tracks uses in
// place of its tracker (there a point's first observation in a message is in the camera that
// owns it, the one whose image it was picked in).
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "omni/core/status.h"
#include "omni/formats/ros2_messages.h"

namespace omni::formats {

inline constexpr const char* kSimTracksTopic = "/sim/tracks";
inline constexpr size_t kTrackPointBytes = 28;  // One observation in the message.

struct TrackPoint {
  Eigen::Vector3f bearing = Eigen::Vector3f::Zero();
  Eigen::Vector2f uv = Eigen::Vector2f::Zero();  // NaN where the camera model cannot project the bearing.
  uint32_t id = 0;
  uint16_t age = 0;
  uint16_t camera = 0;  // Rig index.
};

ros2::PointCloud2 EncodeTracks(int64_t t_ns, const std::vector<TrackPoint>& points);
// The message's observations; an error names the field where the layout is not EncodeTracks'.
Result<std::vector<TrackPoint>> DecodeTracks(const ros2::PointCloud2& message);

}  // namespace omni::formats
