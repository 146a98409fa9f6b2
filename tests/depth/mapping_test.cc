// The world map's pieces on their own: the key index against std::unordered_map, and the TSDF's
// surface against a known plane.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <unordered_map>

#include "omni/depth/mapping.h"

namespace omni::depth {
namespace {

// Keys as the TSDF makes them (21 bits per axis), clustered as a frame's voxels are, through
// several growths and clears: every lookup agrees with std::unordered_map.
TEST(KeyIndex, AgreesWithUnorderedMapThroughGrowthAndClear) {
  std::mt19937_64 rng(3);
  KeyIndex index;
  for (int round = 0; round < 3; ++round) {
    std::unordered_map<uint64_t, uint32_t> ref;
    const int n = 5000 << round;  // 5k, 10k, 20k keys: the index grows past 4096 slots each round.
    for (int i = 0; i < n; ++i) {
      // Neighbouring voxels (small x, y, z) and far ones (any 21 bits).
      const uint64_t x = rng() % (i % 2 ? 64 : 0x1FFFFF), y = rng() % 64, z = rng() % (i % 3 ? 8 : 0x1FFFFF);
      const uint64_t key = x | y << 21 | z << 42;
      const uint32_t value = static_cast<uint32_t>(ref.size());
      const auto [it, inserted] = ref.emplace(key, value);
      ASSERT_EQ(index.FindOrInsert(key, value), it->second);
      (void)inserted;
    }
    ASSERT_EQ(index.size(), ref.size());
    for (const auto& [key, value] : ref) {
      const uint32_t* v = index.Find(key);
      ASSERT_NE(v, nullptr);
      EXPECT_EQ(*v, value);
    }
    EXPECT_EQ(index.Find(uint64_t{1} << 62), nullptr);  // Never inserted (z = 2^20 with y = x = 0).
    index.Clear();
    EXPECT_EQ(index.size(), 0u);
    for (const auto& [key, value] : ref) ASSERT_EQ(index.Find(key), nullptr);
  }
}

// A wall at x = 1.02 m seen from the origin by a fan of rays, over several frames: the extracted
// surface lies on it (its zero crossings within a tenth of a voxel) and covers the fan.
TEST(TsdfVolume, SurfaceOfAPlaneLiesOnIt) {
  TsdfOptions o;  // 5 cm voxels, 25 cm truncation.
  TsdfVolume volume(o);
  const double wall = 1.02;
  std::vector<Eigen::Vector3f> points;
  for (int i = -40; i <= 40; ++i) {
    for (int j = -40; j <= 40; ++j) {
      const Eigen::Vector3d dir(1.0, i * 0.01, j * 0.01);
      points.push_back((dir * wall).cast<float>());  // Hits x = wall.
    }
  }
  for (int frame = 0; frame < 5; ++frame) volume.Integrate(points, Eigen::Vector3d::Zero());
  const formats::PointCloud c = volume.ExtractSurface();
  ASSERT_GT(c.size(), 100u);
  double worst = 0;
  for (const Eigen::Vector3f& p : c.points) {
    if (std::abs(p.y()) > 0.3 || std::abs(p.z()) > 0.3) continue;  // The fan's edges have one-sided support.
    worst = std::max(worst, std::abs(p.x() - wall));
  }
  EXPECT_LT(worst, 0.1 * o.voxel_m);
}

}  // namespace
}  // namespace omni::depth
