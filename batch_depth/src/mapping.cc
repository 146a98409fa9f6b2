#include "omni/depth/mapping.h"

#include <algorithm>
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

// Fibonacci hashing: the product's top bits, which every bit of the key reaches.
size_t KeyIndex::SlotOf(uint64_t key) const { return static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> shift_); }

// The slot that holds `key`, or the empty one where it would go.
size_t KeyIndex::Probe(uint64_t key) const {
  size_t s = SlotOf(key);
  while (slots_[s].key != kNoKey && slots_[s].key != key) s = (s + 1) & (slots_.size() - 1);
  return s;
}

void KeyIndex::Grow() {
  std::vector<Slot> old;
  old.swap(slots_);
  slots_.assign(std::max<size_t>(2 * old.size(), 4096), Slot{});
  shift_ = 64 - __builtin_ctzll(slots_.size());
  for (size_t& u : used_) {
    const Slot moved = old[u];
    u = Probe(moved.key);  // The keys are distinct: an empty slot.
    slots_[u] = moved;
  }
}

uint32_t KeyIndex::FindOrInsert(uint64_t key, uint32_t value_if_new) {
  if (2 * (used_.size() + 1) > slots_.size()) Grow();
  const size_t s = Probe(key);
  if (slots_[s].key == key) return slots_[s].value;
  slots_[s] = Slot{key, value_if_new};
  used_.push_back(s);
  return value_if_new;
}

const uint32_t* KeyIndex::Find(uint64_t key) const {
  if (slots_.empty()) return nullptr;
  const size_t s = Probe(key);
  return slots_[s].key == key ? &slots_[s].value : nullptr;
}

void KeyIndex::Clear() {
  for (const size_t u : used_) slots_[u] = Slot{};
  used_.clear();
}

TsdfVolume::TsdfVolume(const TsdfOptions& o) : o_(o) {}

TsdfVolume::Block* TsdfVolume::FindBlock(int64_t bx, int64_t by, int64_t bz, bool create) {
  const uint64_t key = BlockKey(bx, by, bz);
  if (!create) {
    const uint32_t* i = index_.Find(key);
    return i ? blocks_[*i].get() : nullptr;
  }
  const uint32_t i = index_.FindOrInsert(key, static_cast<uint32_t>(blocks_.size()));
  if (i == blocks_.size()) {
    blocks_.push_back(std::make_unique<Block>());
    block_coords_.push_back({bx, by, bz});
  }
  return blocks_[i].get();
}

TsdfVolume::Voxel* TsdfVolume::Find(int64_t x, int64_t y, int64_t z, bool create) {
  const int64_t bx = FloorDiv(x, kBlock), by = FloorDiv(y, kBlock), bz = FloorDiv(z, kBlock);
  Block* b = FindBlock(bx, by, bz, create);
  if (b == nullptr) return nullptr;
  return &b->v[((z - bz * kBlock) * kBlock + (y - by * kBlock)) * kBlock + (x - bx * kBlock)];
}

const TsdfVolume::Voxel* TsdfVolume::Find(int64_t x, int64_t y, int64_t z) const { return const_cast<TsdfVolume*>(this)->Find(x, y, z, false); }

namespace {

int64_t FloorToInt(double x) {
  const int64_t i = static_cast<int64_t>(x);
  return i - (static_cast<double>(i) > x);
}

}  // namespace

void TsdfVolume::Integrate(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& origin) {
  // Merged integration (as voxblox's merged integrator): the measurements that end in one voxel
  // are nearly the same ray, so they are cast as one, at their weighted mean end point with their
  // summed weight. A frame's ~50k points per pair end in ~12k voxels; the per-voxel update below
  // is a weighted mean, which merging leaves unchanged up to the spread of the bundled points
  // (within a voxel) and the truncation's clamp at the front of the band.
  const double trunc = o_.truncation_m, inv_vox = 1.0 / o_.voxel_m;
  bundles_.clear();
  bundle_index_.Clear();
  uint64_t last_key = ~uint64_t{0};  // No key: they use 63 bits.
  size_t last = 0;                   // The bundle of last_key.
  for (const Eigen::Vector3f& pf : points) {
    const Eigen::Vector3d p = pf.cast<double>();
    const Eigen::Vector3d d = p - origin;
    const double range2 = d.squaredNorm();
    if (!(range2 > trunc * trunc)) continue;  // Also drops NaN.
    const double w = 1.0 / std::max(range2, 0.25);
    const uint64_t key = BlockKey(FloorToInt(p.x() * inv_vox), FloorToInt(p.y() * inv_vox), FloorToInt(p.z() * inv_vox));
    if (key != last_key) {  // Neighbouring pixels mostly end in the same voxel: no lookup for them.
      last_key = key;
      last = bundle_index_.FindOrInsert(key, static_cast<uint32_t>(bundles_.size()));
      if (last == bundles_.size()) bundles_.emplace_back();
    }
    Bundle& b = bundles_[last];
    b.sum += w * p;
    b.weight += w;
  }
  for (const Bundle& b : bundles_) IntegrateRay(b.sum / b.weight, origin, static_cast<float>(b.weight));
}

namespace {

// Voxel coordinates are within +-2^20 (the 21-bit keys): shifted by 2^20 they are positive, and a
// conversion to integer (truncation) floors them.
constexpr int64_t kOffsetInt = int64_t{1} << 20;
constexpr double kOffset = static_cast<double>(kOffsetInt);

}  // namespace

void TsdfVolume::IntegrateRay(const Eigen::Vector3d& p, const Eigen::Vector3d& origin, float w) {
  const double vox = o_.voxel_m, inv_vox = 1.0 / vox, trunc = o_.truncation_m, inv_trunc = 1.0 / trunc;
  const Eigen::Vector3d d = p - origin;
  const double range = d.norm();
  if (!(range > trunc)) return;
  static_assert(kBlock == 8, "block coordinates by shifts");
  // In voxel units: samples every half voxel along the unit direction u, from trunc before the
  // end point to trunc behind it.
  const Eigen::Vector3d u = d / range, o = origin * inv_vox;
  const double range_v = range * inv_vox, trunc_v = trunc * inv_vox;
  const int steps = static_cast<int>(std::floor(4.0 * trunc_v + 1e-9)) + 1;
  int64_t last[3] = {INT64_MIN, 0, 0};
  // The block of the previous voxel: consecutive voxels of a ray are mostly in one 8^3 block.
  int64_t block_at[3] = {INT64_MIN, 0, 0};
  Block* block = nullptr;
  // The sample, offset by 2^20 voxels (the keys' range) so that truncation is the floor.
  const Eigen::Vector3d half_u = 0.5 * u;
  const double centre_along = (Eigen::Vector3d::Constant(0.5) - o).dot(u);  // Voxel (x, y, z)'s centre is at (x, y, z) . u + this along the ray.
  Eigen::Vector3d q = o + (range_v - trunc_v) * u + Eigen::Vector3d::Constant(kOffset);
  for (int k = 0; k < steps; ++k, q += half_u) {
    const int64_t x = static_cast<int64_t>(q.x()) - kOffsetInt, y = static_cast<int64_t>(q.y()) - kOffsetInt, z = static_cast<int64_t>(q.z()) - kOffsetInt;
    if (x == last[0] && y == last[1] && z == last[2]) continue;
    last[0] = x, last[1] = y, last[2] = z;
    // Signed distance of the voxel centre along the ray, positive in front of the surface.
    const double along = static_cast<double>(x) * u.x() + static_cast<double>(y) * u.y() + static_cast<double>(z) * u.z() + centre_along;
    const double sdf = (range_v - along) * vox;
    if (sdf < -trunc) continue;
    const float t = static_cast<float>(std::min(1.0, sdf * inv_trunc));
    const int64_t bx = x >> 3, by = y >> 3, bz = z >> 3;  // Floor division by 8 (arithmetic shift).
    if (bx != block_at[0] || by != block_at[1] || bz != block_at[2]) {
      block = FindBlock(bx, by, bz);
      block_at[0] = bx, block_at[1] = by, block_at[2] = bz;
    }
    Voxel* v = &block->v[((z & 7) * kBlock + (y & 7)) * kBlock + (x & 7)];
    v->sum += t * w;
    v->weight += w;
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
          const float ta = a.tsdf();
          const int64_t x = bc[0] * kBlock + lx, y = bc[1] * kBlock + ly, z = bc[2] * kBlock + lz;
          const Eigen::Vector3d pa((x + 0.5) * vox, (y + 0.5) * vox, (z + 0.5) * vox);
          const int64_t nb[3][3] = {{x + 1, y, z}, {x, y + 1, z}, {x, y, z + 1}};
          for (int k = 0; k < 3; ++k) {
            const Voxel* n = Find(nb[k][0], nb[k][1], nb[k][2]);
            if (n == nullptr || n->weight < wmin) continue;
            // A crossing between observed values only (a truncated +1/-1 jump is not a surface).
            const float tn = n->tsdf();
            if ((ta > 0) == (tn > 0) || std::abs(ta - tn) > 1.5f) continue;
            const double s = ta / (ta - tn);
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

Status MappingOptions::Validate() const {
  if (!(voxel_m > 0)) return InvalidArgumentError("mapping.voxel_m must be > 0");
  if (!(max_range_m > 0)) return InvalidArgumentError("mapping.max_range_m must be > 0");
  if (min_voxel_points < 1) return InvalidArgumentError("mapping.min_voxel_points must be >= 1");
  if (fusion != "tsdf" && fusion != "voxel") return InvalidArgumentError("mapping.fusion must be tsdf or voxel, got '" + fusion + "'");
  OMNI_RETURN_IF_ERROR(tsdf.Validate());
  return octomap.Validate();
}

std::vector<Eigen::Vector3f> PointsInWorld(const std::vector<Eigen::Vector3f>& points_body, const SE3& T_body_rect, const SE3& T_world_body, double max_range_m,
                                           Eigen::Vector3d* origin_world) {
  const Eigen::Vector3f origin_body = T_body_rect.translation().cast<float>();
  const double max_range2 = max_range_m * max_range_m;
  std::vector<Eigen::Vector3f> mapped;
  mapped.reserve(points_body.size());
  // The pose as a matrix once (SE3's quaternion product per point costs twice the multiplications).
  const Eigen::Matrix3d R = T_world_body.rotation();
  const Eigen::Vector3d t = T_world_body.translation();
  for (const auto& p : points_body) {
    if ((p - origin_body).squaredNorm() > max_range2) continue;
    mapped.push_back((R * p.cast<double>() + t).cast<float>());
  }
  if (origin_world) *origin_world = (T_world_body * T_body_rect).translation();
  return mapped;
}

Result<std::unique_ptr<WorldMap>> WorldMap::Create(const MappingOptions& options, bool cloud, bool octomap, size_t queue_frames) {
  OMNI_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<WorldMap> m(new WorldMap());
  m->o_ = options;
  m->max_queue_ = std::max<size_t>(queue_frames, 1);
  if (cloud && options.fusion == "tsdf") m->tsdf_ = std::make_unique<TsdfVolume>(options.tsdf);
  if (cloud && options.fusion == "voxel") m->voxels_ = std::make_unique<VoxelCloud>(options.voxel_m);
  if (octomap) {
    OMNI_ASSIGN_OR_RETURN(m->octomap_, OccupancyMap::Create(options.octomap));
  }
  m->thread_ = std::thread([p = m.get()] { p->Run(); });
  return m;
}

WorldMap::~WorldMap() {
  {
    std::lock_guard<std::mutex> l(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void WorldMap::Add(DepthFrame* frame, const std::vector<StereoPair>& pairs, const SE3& T_world_body) {
  if (!tsdf_ && !voxels_ && !octomap_) return;
  Job job;
  job.T_world_body = T_world_body;
  for (PairResult& pr : frame->pairs) {
    if (!pr.computed || pr.pair < 0 || static_cast<size_t>(pr.pair) >= pairs.size()) continue;
    job.points_body.push_back(std::move(pr.points_body));
    job.T_body_rect.push_back(pairs[pr.pair].T_body_rect);
    pr.points_body.clear();
  }
  std::unique_lock<std::mutex> l(mu_);
  cv_.wait(l, [&] { return queue_.size() < max_queue_; });
  queue_.push_back(std::move(job));
  cv_.notify_all();
}

void WorldMap::Run() {
  for (;;) {
    Job job;
    {
      std::unique_lock<std::mutex> l(mu_);
      cv_.wait(l, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // Stopped, and nothing left to fuse.
      job = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
    }
    cv_.notify_all();  // Room in the queue.
    Fuse(job);
    {
      std::lock_guard<std::mutex> l(mu_);
      busy_ = false;
    }
    cv_.notify_all();
  }
}

void WorldMap::Fuse(const Job& job) {
  for (size_t k = 0; k < job.points_body.size(); ++k) {
    Eigen::Vector3d origin;
    const std::vector<Eigen::Vector3f> mapped = PointsInWorld(job.points_body[k], job.T_body_rect[k], job.T_world_body, o_.max_range_m, &origin);
    if (tsdf_) tsdf_->Integrate(mapped, origin);
    if (voxels_)
      for (const auto& p : mapped) voxels_->Add(p);
    if (octomap_) octomap_->Insert(mapped, origin);
  }
}

void WorldMap::Wait() {
  std::unique_lock<std::mutex> l(mu_);
  cv_.wait(l, [&] { return queue_.empty() && !busy_; });
}

formats::PointCloud WorldMap::Cloud() {
  Wait();
  if (tsdf_) return tsdf_->ExtractSurface();
  if (voxels_) return voxels_->Cloud(static_cast<size_t>(o_.min_voxel_points));
  return {};
}

const OccupancyMap* WorldMap::octomap() {
  Wait();
  return octomap_.get();
}

}  // namespace omni::depth
