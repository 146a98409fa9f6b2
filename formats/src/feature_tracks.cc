#include "omni/formats/feature_tracks.h"

#include <cstring>
#include <string>

namespace omni::formats {
namespace {

using ros2::PointField;

const std::vector<PointField>& TrackFields() {
  static const std::vector<PointField> fields = {{"x", 0, PointField::kFloat32, 1},   {"y", 4, PointField::kFloat32, 1},     {"z", 8, PointField::kFloat32, 1},
                                                 {"u", 12, PointField::kFloat32, 1},  {"v", 16, PointField::kFloat32, 1},    {"id", 20, PointField::kUint32, 1},
                                                 {"age", 24, PointField::kUint16, 1}, {"camera", 26, PointField::kUint16, 1}};
  return fields;
}

}  // namespace

ros2::PointCloud2 EncodeTracks(int64_t t_ns, const std::vector<TrackPoint>& points) {
  ros2::PointCloud2 m;
  m.header.stamp = ros2::TimeFromNs(t_ns);
  m.header.frame_id = "camera";
  m.fields = TrackFields();
  m.point_step = kTrackPointBytes;
  m.width = static_cast<uint32_t>(points.size());
  m.row_step = m.point_step * m.width;
  m.data.resize(m.row_step);
  uint8_t* p = m.data.data();
  for (const TrackPoint& t : points) {
    const float xyzuv[5] = {t.bearing.x(), t.bearing.y(), t.bearing.z(), t.uv.x(), t.uv.y()};
    std::memcpy(p, xyzuv, 20);
    std::memcpy(p + 20, &t.id, 4);
    std::memcpy(p + 24, &t.age, 2);
    std::memcpy(p + 26, &t.camera, 2);
    p += m.point_step;
  }
  return m;
}

Result<std::vector<TrackPoint>> DecodeTracks(const ros2::PointCloud2& m) {
  const std::vector<PointField>& want = TrackFields();
  if (m.fields.size() != want.size()) {
    return InvalidArgumentError("feature tracks: " + std::to_string(m.fields.size()) + " fields, expected " + std::to_string(want.size()));
  }
  for (size_t i = 0; i < want.size(); ++i) {
    const PointField& f = m.fields[i];
    if (f.name != want[i].name || f.offset != want[i].offset || f.datatype != want[i].datatype || f.count != 1) {
      return InvalidArgumentError("feature tracks: field " + std::to_string(i) + " '" + f.name + "' is not '" + want[i].name + "' at offset " +
                                  std::to_string(want[i].offset));
    }
  }
  if (m.is_bigendian) return InvalidArgumentError("feature tracks: big-endian data");
  if (m.point_step != kTrackPointBytes) return InvalidArgumentError("feature tracks: point_step " + std::to_string(m.point_step) + ", expected 28");
  const uint64_t n = static_cast<uint64_t>(m.width) * m.height;
  if (m.data.size() != n * kTrackPointBytes) {
    return InvalidArgumentError("feature tracks: " + std::to_string(m.data.size()) + " data bytes for " + std::to_string(n) + " points");
  }
  std::vector<TrackPoint> out(n);
  const uint8_t* p = m.data.data();
  for (TrackPoint& t : out) {
    float xyzuv[5];
    std::memcpy(xyzuv, p, 20);
    std::memcpy(&t.id, p + 20, 4);
    std::memcpy(&t.age, p + 24, 2);
    std::memcpy(&t.camera, p + 26, 2);
    t.bearing = Eigen::Vector3f(xyzuv[0], xyzuv[1], xyzuv[2]);
    t.uv = Eigen::Vector2f(xyzuv[3], xyzuv[4]);
    p += kTrackPointBytes;
  }
  return out;
}

}  // namespace omni::formats
