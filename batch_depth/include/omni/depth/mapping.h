#pragma once
// Accumulating depth into a world model: a voxel-downsampled cloud and an OctoMap occupancy map.
#include <array>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "omni/core/se3.h"
#include "omni/core/status.h"
#include "omni/depth/depth_estimator.h"
#include "omni/depth/virtual_stereo.h"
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
  double voxel_m = 0.05;       // Voxel size.
  double truncation_m = 0.25;  // Signed distances are cut at +-this.
  double min_weight = 4.0;     // Voxels with less accumulated weight do not make surface points.
  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("voxel_m", &voxel_m, "TSDF voxel size, m");
    v.Field("truncation_m", &truncation_m, "signed distances are truncated at +-this, m");
    v.Field("min_weight", &min_weight, "voxels with less weight (1 per measurement at 1 m) make no surface");
  }
};

// Voxel and block keys (63 bits) -> indices, by open addressing with Fibonacci hashing; at most half
// full. Clear() costs its entries, not its capacity.
class KeyIndex {
 public:
  // The index stored for `key`, or `value_if_new` stored and returned if there is none.
  uint32_t FindOrInsert(uint64_t key, uint32_t value_if_new);
  // Nullptr if `key` has no index.
  const uint32_t* Find(uint64_t key) const;
  void Clear();
  size_t size() const { return used_.size(); }

 private:
  static constexpr uint64_t kNoKey = ~uint64_t{0};
  struct Slot {
    uint64_t key = kNoKey;
    uint32_t value = 0;
  };
  size_t SlotOf(uint64_t key) const;
  size_t Probe(uint64_t key) const;
  void Grow();
  std::vector<Slot> slots_;
  std::vector<size_t> used_;  // Occupied slots, in insertion order.
  int shift_ = 64;            // 64 - log2(capacity).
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
    float sum = 0, weight = 0;  // Of the measurements' weighted truncated distances: an update is two adds.
    float tsdf() const { return weight > 0 ? sum / weight : 0.0f; }
  };
  struct Block {
    std::array<Voxel, kBlockVoxels> v;
  };
  Block* FindBlock(int64_t bx, int64_t by, int64_t bz, bool create = true);
  Voxel* Find(int64_t x, int64_t y, int64_t z, bool create);
  void IntegrateRay(const Eigen::Vector3d& end, const Eigen::Vector3d& origin, float weight);
  const Voxel* Find(int64_t x, int64_t y, int64_t z) const;
  TsdfOptions o_;
  KeyIndex index_;  // Block key -> blocks_.
  std::vector<std::unique_ptr<Block>> blocks_;
  std::vector<std::array<int64_t, 3>> block_coords_;
  // Integrate's scratch, reused: the measurements bundled per end voxel, in the order their voxels
  // were first met, and their index by voxel key (a few thousand per pair: it stays in cache).
  struct Bundle {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double weight = 0;
  };
  std::vector<Bundle> bundles_;
  KeyIndex bundle_index_;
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

// What a depth run builds its world model with, in batch (`omni depth`) and live (`omni live`).
struct MappingOptions {
  std::string fusion = "tsdf";  // tsdf (signed distance fusion, surface at zero crossings) or voxel (centroids).
  TsdfOptions tsdf;
  double voxel_m = 0.05;     // World cloud voxel size for fusion: voxel, m.
  double max_range_m = 5.0;  // Points farther than this from their camera are not mapped, m.
  int min_voxel_points = 2;  // fusion: voxel: voxels seen fewer times are dropped.
  OccupancyOptions octomap;

  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("fusion", &fusion, "world cloud fusion: tsdf or voxel");
    v.Section("tsdf", "signed distance fusion", [&](auto& s) { tsdf.VisitFields(s); });
    v.Field("voxel_m", &voxel_m, "world cloud voxel size for fusion: voxel, m");
    v.Field("max_range_m", &max_range_m, "points farther than this from their camera are not mapped, m");
    v.Field("min_voxel_points", &min_voxel_points, "drop voxels with fewer points than this");
    v.Section("octomap", "occupancy map", [&](auto& s) { octomap.VisitFields(s); });
  }
};

// A pair's body-frame points mapped into the world (those within max_range_m of the pair's
// rectified camera, at T_body_rect), and that camera's world position (the rays' origin for fusion).
std::vector<Eigen::Vector3f> PointsInWorld(const std::vector<Eigen::Vector3f>& points_body, const SE3& T_body_rect, const SE3& T_world_body, double max_range_m,
                                           Eigen::Vector3d* origin_world);

// The world model of a depth run, one stage for batch and live: the fused cloud (mapping.fusion:
// tsdf, or voxel centroids) and, when asked for, the OctoMap. Fusion runs on a thread of its own
// behind a bounded queue: Add returns once the frame's points are queued (it waits only while
// `queue_frames` frames are waiting), so the stereo of the next frame set runs beside the fusion
// of this one. One thread adds; Cloud() and the OctoMap accessors first wait for the queue.
class WorldMap {
 public:
  static Result<std::unique_ptr<WorldMap>> Create(const MappingOptions& options, bool cloud, bool octomap, size_t queue_frames = 3);
  ~WorldMap();
  WorldMap(const WorldMap&) = delete;
  WorldMap& operator=(const WorldMap&) = delete;

  // The pairs' points (moved out of `frame`), posed by T_world_body.
  void Add(DepthFrame* frame, const std::vector<StereoPair>& pairs, const SE3& T_world_body);
  // Every queued frame fused, then the cloud: the TSDF's surface, or the voxel centroids.
  formats::PointCloud Cloud();
  const OccupancyMap* octomap();  // After the queue; null without one.

 private:
  struct Job {
    std::vector<std::vector<Eigen::Vector3f>> points_body;  // Per pair.
    std::vector<SE3> T_body_rect;
    SE3 T_world_body;
  };
  WorldMap() = default;
  void Run();
  void Fuse(const Job& job);
  void Wait();

  MappingOptions o_;
  std::unique_ptr<TsdfVolume> tsdf_;
  std::unique_ptr<VoxelCloud> voxels_;
  std::unique_ptr<OccupancyMap> octomap_;
  size_t max_queue_ = 3;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Job> queue_;
  bool busy_ = false, stop_ = false;
  std::thread thread_;
};

}  // namespace omni::depth
