#pragma once
// Point clouds (PLY and PCD, ASCII or binary little-endian) and float depth maps (OpenEXR).

#include <Eigen/Core>

#include <array>
#include <string>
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

  size_t size() const { return points.size(); }
  // Every optional attribute is empty or the size of `points`.
  Status Validate() const;
};

// PLY: vertex element with x y z (float or double) and optional red green blue (uchar),
// nx ny nz, and one more float property (the scalar). Other properties are read and ignored.
Status WritePly(const std::string& path, const PointCloud& cloud, bool binary = true);
Result<PointCloud> ReadPly(const std::string& path);

// PCD v0.7: fields x y z [rgb] [normal_x normal_y normal_z] [scalar], DATA ascii or binary
// (binary_compressed is reported as unsupported).
Status WritePcd(const std::string& path, const PointCloud& cloud, bool binary = true);
Result<PointCloud> ReadPcd(const std::string& path);

// Either, by extension (.ply / .pcd).
Result<PointCloud> ReadPointCloud(const std::string& path);
Status WritePointCloud(const std::string& path, const PointCloud& cloud);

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
