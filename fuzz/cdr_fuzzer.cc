// libFuzzer target: arbitrary bytes through every ROS 2 CDR decoder OmniKit has (what MCAP and
// ROS 2 bag messages hold). Property: a message that decodes encodes to bytes that decode to a
// message encoding to the same bytes (the encoding is canonical after one pass); a PointCloud2 in
// the feature-track layout decodes to points that encode back to the same data.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "omni/formats/feature_tracks.h"
#include "omni/formats/ros2_messages.h"

using namespace omni::formats::ros2;

namespace {
template <typename T>
void RoundTrip(const std::string& bytes) {
  auto m = Decode<T>(bytes);
  if (!m.ok()) return;
  const std::string once = Encode(*m);
  auto again = Decode<T>(once);
  if (!again.ok() || Encode(*again) != once) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  RoundTrip<Image>(bytes);
  RoundTrip<CompressedImage>(bytes);
  RoundTrip<Imu>(bytes);
  RoundTrip<PoseStamped>(bytes);
  RoundTrip<PoseWithCovarianceStamped>(bytes);
  RoundTrip<Odometry>(bytes);
  RoundTrip<TransformStamped>(bytes);
  RoundTrip<TFMessage>(bytes);
  RoundTrip<PointCloud2>(bytes);
  // A cloud in the feature-track layout (/vio/tracks, /sim/tracks): its points encode to the same data.
  if (auto cloud = Decode<PointCloud2>(bytes); cloud.ok()) {
    if (auto points = omni::formats::DecodeTracks(*cloud); points.ok()) {
      const PointCloud2 once = omni::formats::EncodeTracks(0, *points);
      auto again = omni::formats::DecodeTracks(once);
      if (!again.ok() || omni::formats::EncodeTracks(0, *again).data != once.data) std::abort();
    }
  }
  RoundTrip<TimeReference>(bytes);
  RoundTrip<CameraInfo>(bytes);
  RoundTrip<Path>(bytes);
  RoundTrip<Vector3Stamped>(bytes);
  RoundTrip<DiagnosticArray>(bytes);
  return 0;
}
