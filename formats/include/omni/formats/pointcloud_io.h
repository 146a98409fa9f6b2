#pragma once
// Point clouds (PLY, PCD, LAS) and float depth maps (OpenEXR). Readers take what other tools write,
// never allocate more than the input can hold, and name the file and the field in their errors.

#include <Eigen/Core>

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "omni/core/status.h"

namespace omni::formats {

// Optional attributes are empty or have one entry per point.
struct PointCloud {
  std::vector<Eigen::Vector3f> points;             // Metres.
  std::vector<std::array<uint8_t, 3>> colors;      // RGB.
  std::vector<Eigen::Vector3f> normals;            // Unit normals.
  std::vector<float> scalars;                      // One value per point (e.g. an error in metres).
  std::string scalar_name = "scalar";
  // PCD's VIEWPOINT (tx ty tz qw qx qy qz): the sensor pose the points were taken from. Kept as
  // metadata and written back; points are not moved by it (as PCL's reader does).
  std::array<double, 7> viewpoint = {0, 0, 0, 1, 0, 0, 0};

  size_t size() const { return points.size(); }
  // Every optional attribute is empty or the size of `points`.
  Status Validate() const;
};

// What a reader saw besides the points.
struct PointCloudFileInfo {
  std::string format;            // "ply", "pcd", "las".
  std::string encoding;          // PLY: ascii / binary_little_endian / binary_big_endian; PCD: ascii / binary /
                                 // binary_compressed; LAS: "1.2 format 3".
  size_t width = 0, height = 1;  // PCD organized clouds: width x height (height 1: unorganized).
  size_t dropped_invalid = 0;    // Points with a NaN or infinite coordinate (organized clouds' holes), not kept.
  std::vector<std::string> fields;  // Every field / property of a point, in file order.
  std::vector<std::string> warnings;  // Findings a user should see (each names the file).
};

// PLY (ascii, binary_little_endian, binary_big_endian; as CloudCompare, Open3D, Meshlab and PCL
// write it): the vertex element's x y z (float or double, any order), red green blue (uchar; ushort
// and float colours are scaled), nx ny nz, and the first other scalar property; other properties,
// list properties and other elements (faces) are read past and ignored. Written: float x y z,
// uchar colours, float normals and scalar.
Status WritePly(const std::string& path, const PointCloud& cloud, bool binary = true);
Result<PointCloud> ReadPly(const std::string& path, PointCloudFileInfo* info = nullptr);
Result<PointCloud> ParsePly(const std::string& name, std::string_view data, PointCloudFileInfo* info = nullptr);

// PCD v0.5-0.7 (PCL): DATA ascii, binary or binary_compressed (LZF, one column per field, as PCL
// writes by default); any field order, COUNT > 1 fields (read past), packed rgb (F) / rgba (U),
// normal_x/y/z, the first other single-value field as the scalar, organized clouds (WIDTH x
// HEIGHT, NaN points dropped and counted), VIEWPOINT.
enum class PcdData { kAscii, kBinary, kBinaryCompressed };
const char* ToString(PcdData d);
Result<PcdData> PcdDataFromString(std::string_view name);
Status WritePcd(const std::string& path, const PointCloud& cloud, PcdData data);
inline Status WritePcd(const std::string& path, const PointCloud& cloud, bool binary = true) {
  return WritePcd(path, cloud, binary ? PcdData::kBinary : PcdData::kAscii);
}
Result<PointCloud> ReadPcd(const std::string& path, PointCloudFileInfo* info = nullptr);
Result<PointCloud> ParsePcd(const std::string& name, std::string_view data, PointCloudFileInfo* info = nullptr);

// LAS 1.0-1.4 (ASPRS; survey LiDAR, CloudCompare, PDAL), point data formats 0-10: coordinates
// through the header's scale and offset, RGB (formats 2, 3, 5, 7, 8, 10; 16-bit values scaled to
// 8 bits unless every value fits 8 bits), intensity as the scalar. LAZ (LASzip-compressed) is
// refused with how to convert it. Written: LAS 1.2, format 0 (or 2 with colours), 0.1 mm
// resolution; the scalar is not written.
Status WriteLas(const std::string& path, const PointCloud& cloud);
Result<PointCloud> ReadLas(const std::string& path, PointCloudFileInfo* info = nullptr);
Result<PointCloud> ParseLas(const std::string& name, std::string_view data, PointCloudFileInfo* info = nullptr);

// Any of them, by extension (.ply / .pcd / .las; .laz is refused with how to convert it).
struct PointCloudWriteOptions {
  bool binary = true;                  // PLY and PCD: binary (false: ascii).
  bool pcd_compressed = false;         // PCD: binary_compressed (PCL's default).
};
Result<PointCloud> ReadPointCloud(const std::string& path, PointCloudFileInfo* info = nullptr);
Status WritePointCloud(const std::string& path, const PointCloud& cloud, const PointCloudWriteOptions& options = {});

// LZF (liblzf's format, which PCD binary_compressed uses). Decompress fails on malformed input or
// when the output would not be exactly `size` bytes.
std::string LzfCompress(std::string_view in);
Result<std::string> LzfDecompress(std::string_view in, size_t size);

struct DepthImage {
  int width = 0;
  int height = 0;
  std::vector<float> depth;  // Row-major, metres along the optical axis; NaN = no depth.
};

// Single-channel float OpenEXR ("Z"), lossless ZIP compression.
Status WriteDepthExr(const std::string& path, const DepthImage& depth);
// Reads channel "Z" (or "Y", or "R" for files written by other tools).
Result<DepthImage> ReadDepthExr(const std::string& path);

}  // namespace omni::formats
