#include "omni/depth/mapping.h"

#include <cmath>

#include <octomap/OcTree.h>

namespace omni::depth {
namespace {

// 21 bits per axis (+-1 048 576 voxels: +-52 km at 5 cm).
uint64_t VoxelKey(const Eigen::Vector3f& p, double voxel) {
  auto q = [&](float x) { return static_cast<uint64_t>(static_cast<int64_t>(std::floor(x / voxel)) + (1 << 20)) & 0x1FFFFF; };
  return q(p.x()) | (q(p.y()) << 21) | (q(p.z()) << 42);
}

}  // namespace

void VoxelCloud::Add(const Eigen::Vector3f& p) {
  if (!p.allFinite()) return;
  Acc& a = voxels_[VoxelKey(p, voxel_)];
  a.sum += p.cast<double>();
  ++a.n;
}

formats::PointCloud VoxelCloud::Cloud(size_t min_points) const {
  formats::PointCloud c;
  c.scalar_name = "count";
  for (const auto& [key, a] : voxels_) {
    if (a.n < min_points) continue;
    c.points.push_back((a.sum / a.n).cast<float>());
    c.scalars.push_back(static_cast<float>(a.n));
  }
  return c;
}

Status TsdfOptions::Validate() const {
  if (!(voxel_m > 0)) return InvalidArgumentError("tsdf.voxel_m must be > 0");
  if (!(truncation_m >= 2 * voxel_m)) return InvalidArgumentError("tsdf.truncation_m must be at least two voxels");
  if (!(min_weight >= 0)) return InvalidArgumentError("tsdf.min_weight must be >= 0");
  return Status::Ok();
}

namespace {

uint64_t BlockKey(int64_t bx, int64_t by, int64_t bz) {
  auto q = [](int64_t a) { return static_cast<uint64_t>(a + (1 << 20)) & 0x1FFFFF; };
  return q(bx) | (q(by) << 21) | (q(bz) << 42);
}

int64_t FloorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

}  // namespace

TsdfVolume::TsdfVolume(const TsdfOptions& o) : o_(o) {}

TsdfVolume::Voxel* TsdfVolume::Find(int64_t x, int64_t y, int64_t z, bool create) {
  const int64_t bx = FloorDiv(x, kBlock), by = FloorDiv(y, kBlock), bz = FloorDiv(z, kBlock);
  const uint64_t key = BlockKey(bx, by, bz);
  auto it = index_.find(key);
  if (it == index_.end()) {
    if (!create) return nullptr;
    it = index_.emplace(key, blocks_.size()).first;
    blocks_.push_back(std::make_unique<Block>());
    block_coords_.push_back({bx, by, bz});
  }
  const int64_t lx = x - bx * kBlock, ly = y - by * kBlock, lz = z - bz * kBlock;
  return &blocks_[it->second]->v[(lz * kBlock + ly) * kBlock + lx];
}

const TsdfVolume::Voxel* TsdfVolume::Find(int64_t x, int64_t y, int64_t z) const {
  return const_cast<TsdfVolume*>(this)->Find(x, y, z, false);
}

void TsdfVolume::Integrate(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& origin) {
  const double vox = o_.voxel_m, trunc = o_.truncation_m, step = 0.5 * vox;
  for (const Eigen::Vector3f& pf : points) {
    const Eigen::Vector3d p = pf.cast<double>();
    const Eigen::Vector3d d = p - origin;
    const double range = d.norm();
    if (!(range > trunc)) continue;
    const Eigen::Vector3d dir = d / range;
    const float w = static_cast<float>(1.0 / std::max(range * range, 0.25));
    int64_t last[3] = {INT64_MIN, 0, 0};
    for (double s = range - trunc; s <= range + trunc; s += step) {
      const Eigen::Vector3d q = origin + s * dir;
      const int64_t x = static_cast<int64_t>(std::floor(q.x() / vox)), y = static_cast<int64_t>(std::floor(q.y() / vox)),
                    z = static_cast<int64_t>(std::floor(q.z() / vox));
      if (x == last[0] && y == last[1] && z == last[2]) continue;
      last[0] = x, last[1] = y, last[2] = z;
      // Signed distance of the voxel centre along the ray, positive in front of the surface.
      const Eigen::Vector3d centre((x + 0.5) * vox, (y + 0.5) * vox, (z + 0.5) * vox);
      const double sdf = range - (centre - origin).dot(dir);
      if (sdf < -trunc) continue;
      const float t = static_cast<float>(std::min(1.0, sdf / trunc));
      Voxel* v = Find(x, y, z, true);
      v->tsdf = (v->tsdf * v->weight + t * w) / (v->weight + w);
      v->weight += w;
    }
  }
}

formats::PointCloud TsdfVolume::ExtractSurface() const {
  formats::PointCloud c;
  c.scalar_name = "weight";
  const double vox = o_.voxel_m;
  const float wmin = static_cast<float>(o_.min_weight);
  for (size_t b = 0; b < blocks_.size(); ++b) {
    const auto& bc = block_coords_[b];
    for (int lz = 0; lz < kBlock; ++lz) {
      for (int ly = 0; ly < kBlock; ++ly) {
        for (int lx = 0; lx < kBlock; ++lx) {
          const Voxel& a = blocks_[b]->v[(lz * kBlock + ly) * kBlock + lx];
          if (a.weight < wmin) continue;
          const int64_t x = bc[0] * kBlock + lx, y = bc[1] * kBlock + ly, z = bc[2] * kBlock + lz;
          const Eigen::Vector3d pa((x + 0.5) * vox, (y + 0.5) * vox, (z + 0.5) * vox);
          const int64_t nb[3][3] = {{x + 1, y, z}, {x, y + 1, z}, {x, y, z + 1}};
          for (int k = 0; k < 3; ++k) {
            const Voxel* n = Find(nb[k][0], nb[k][1], nb[k][2]);
            if (n == nullptr || n->weight < wmin) continue;
            // A crossing between observed values only (a truncated +1/-1 jump is not a surface).
            if ((a.tsdf > 0) == (n->tsdf > 0) || std::abs(a.tsdf - n->tsdf) > 1.5f) continue;
            const double s = a.tsdf / (a.tsdf - n->tsdf);
            Eigen::Vector3d p = pa;
            p[k] += s * vox;
            c.points.push_back(p.cast<float>());
            c.scalars.push_back(std::min(a.weight, n->weight));
          }
        }
      }
    }
  }
  return c;
}

Status OccupancyOptions::Validate() const {
  if (!(resolution_m >= 0.01 && resolution_m <= 5)) return InvalidArgumentError("octomap.resolution_m must be in [0.01, 5]");
  if (!(max_range_m > 0)) return InvalidArgumentError("octomap.max_range_m must be > 0");
  return Status::Ok();
}

struct OccupancyMap::Impl {
  explicit Impl(double res) : tree(res) {}
  octomap::OcTree tree;
};

Result<std::unique_ptr<OccupancyMap>> OccupancyMap::Create(const OccupancyOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  std::unique_ptr<OccupancyMap> m(new OccupancyMap);
  m->impl_ = std::make_unique<Impl>(o.resolution_m);
  m->options_ = o;
  return m;
}

OccupancyMap::~OccupancyMap() = default;

void OccupancyMap::Insert(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& origin) {
  octomap::Pointcloud scan;
  scan.reserve(points.size());
  for (const auto& p : points) scan.push_back(p.x(), p.y(), p.z());
  // Discretized insertion: one ray per end voxel, which is what makes dense stereo affordable.
  impl_->tree.insertPointCloud(scan, octomap::point3d(origin.x(), origin.y(), origin.z()), options_.max_range_m,
                               /*lazy_eval=*/false, /*discretize=*/true);
}

size_t OccupancyMap::num_leaves() const { return impl_->tree.getNumLeafNodes(); }

size_t OccupancyMap::num_occupied() const {
  size_t n = 0;
  for (auto it = impl_->tree.begin_leafs(); it != impl_->tree.end_leafs(); ++it) n += impl_->tree.isNodeOccupied(*it) ? 1 : 0;
  return n;
}

Status OccupancyMap::WriteBinary(const std::string& path) const {
  const std::string tmp = path + ".partial";
  if (!impl_->tree.writeBinaryConst(tmp)) return IoError("cannot write OctoMap '" + tmp + "'");
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return IoError("cannot move '" + tmp + "' to '" + path + "'");
  return Status::Ok();
}

}  // namespace omni::depth
