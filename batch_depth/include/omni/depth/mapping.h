#pragma once
// Accumulating depth into a world model: a voxel-downsampled cloud and an OctoMap occupancy map.
#include <array>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "omni/core/se3.h"
#include "omni/core/status.h"
#include "omni/formats/pointcloud_io.h"

namespace omni::depth {

// Points averaged per voxel (the centroid of each occupied voxel), with the number of points
// that fell into it.
class VoxelCloud {
 public:
  explicit VoxelCloud(double voxel_m) : voxel_(voxel_m) {}
  void Add(const Eigen::Vector3f& p_world);
  size_t size() const { return voxels_.size(); }
  // Centroids; `scalars` holds each voxel's point count.
  formats::PointCloud Cloud(size_t min_points = 1) const;

 private:
  struct Acc {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    uint32_t n = 0;
  };
  double voxel_;
  std::unordered_map<uint64_t, Acc> voxels_;
};

// Truncated signed distance fusion (KinectFusion-style) on a sparse grid of 8^3-voxel blocks:
// every depth measurement updates the voxels along its ray within +-truncation of its end, with a
// weight that falls with range, and the surface is extracted at the zero crossings. Averaging
// along the rays is what turns noisy far-range stereo into a thin surface.
struct TsdfOptions {
  double voxel_m = 0.05;        // Voxel size.
  double truncation_m = 0.25;   // Signed distances are cut at +-this.
  double min_weight = 4.0;      // Voxels with less accumulated weight do not make surface points.
  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("voxel_m", &voxel_m, "TSDF voxel size, m");
    v.Field("truncation_m", &truncation_m, "signed distances are truncated at +-this, m");
    v.Field("min_weight", &min_weight, "voxels with less weight (1 per measurement at 1 m) make no surface");
  }
};

class TsdfVolume {
 public:
  explicit TsdfVolume(const TsdfOptions& options);
  // Measurements `points_world` seen from `origin_world`; each weighs 1 / range^2 (range in m).
  void Integrate(const std::vector<Eigen::Vector3f>& points_world, const Eigen::Vector3d& origin_world);
  size_t num_voxels() const { return blocks_.size() * kBlockVoxels; }
  // Zero crossings between voxel neighbours along x, y and z, interpolated; scalars = weight.
  formats::PointCloud ExtractSurface() const;

 private:
  static constexpr int kBlock = 8, kBlockVoxels = kBlock * kBlock * kBlock;
  struct Voxel {
    float tsdf = 0, weight = 0;
  };
  struct Block {
    std::array<Voxel, kBlockVoxels> v;
  };
  Voxel* Find(int64_t x, int64_t y, int64_t z, bool create);
  const Voxel* Find(int64_t x, int64_t y, int64_t z) const;
  TsdfOptions o_;
  std::unordered_map<uint64_t, size_t> index_;
  std::vector<std::unique_ptr<Block>> blocks_;
  std::vector<std::array<int64_t, 3>> block_coords_;
};

struct OccupancyOptions {
  double resolution_m = 0.1;  // Leaf size.
  double max_range_m = 5.0;   // Rays longer than this are cut (free space up to it, no hit).
  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("resolution_m", &resolution_m, "OctoMap leaf size, m");
    v.Field("max_range_m", &max_range_m, "rays are inserted up to this range, m");
  }
};

// OctoMap by ray insertion (free along each ray, occupied at its end).
class OccupancyMap {
 public:
  static Result<std::unique_ptr<OccupancyMap>> Create(const OccupancyOptions& options);
  ~OccupancyMap();
  // Points in the world frame, seen from `origin_world`.
  void Insert(const std::vector<Eigen::Vector3f>& points_world, const Eigen::Vector3d& origin_world);
  size_t num_leaves() const;
  size_t num_occupied() const;
  // Writes the compact binary format (.bt) that octovis and ROS' octomap_server read.
  Status WriteBinary(const std::string& path) const;

 private:
  OccupancyMap() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  OccupancyOptions options_;
};

}  // namespace omni::depth
