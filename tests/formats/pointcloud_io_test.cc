// PLY / PCD / OpenEXR round trips and damaged-file errors.
#include "omni/formats/pointcloud_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "omni/core/file_util.h"
#include "test_data.h"

namespace omni::formats {
namespace {

PointCloud Sample(bool attributes) {
  PointCloud c;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-10, 10);
  for (int i = 0; i < 500; ++i) {
    c.points.emplace_back(u(rng), u(rng), u(rng));
    if (attributes) {
      c.colors.push_back({static_cast<uint8_t>(i), static_cast<uint8_t>(255 - i % 256), static_cast<uint8_t>(i * 7)});
      c.normals.push_back(Eigen::Vector3f(u(rng), u(rng), u(rng)).normalized());
      c.scalars.push_back(u(rng) * 0.01f);
    }
  }
  c.scalar_name = "error_m";
  return c;
}

void ExpectSame(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.colors.size(), b.colors.size());
  ASSERT_EQ(a.normals.size(), b.normals.size());
  ASSERT_EQ(a.scalars.size(), b.scalars.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.points[i], b.points[i]) << i;  // float written with 9 digits or as bits: exact.
    if (!a.colors.empty()) {
      EXPECT_EQ(a.colors[i], b.colors[i]);
    }
    if (!a.normals.empty()) {
      EXPECT_EQ(a.normals[i], b.normals[i]);
    }
    if (!a.scalars.empty()) {
      EXPECT_EQ(a.scalars[i], b.scalars[i]);
    }
  }
  if (!a.scalars.empty()) {
    EXPECT_EQ(b.scalar_name, a.scalar_name);
  }
}

TEST(PointCloudIo, PlyAndPcdRoundTrips) {
  const std::string dir = testing::MakeTempDir();
  for (bool attributes : {false, true}) {
    const PointCloud c = Sample(attributes);
    for (bool binary : {true, false}) {
      SCOPED_TRACE(std::string(attributes ? "attributes " : "xyz ") + (binary ? "binary" : "ascii"));
      ASSERT_TRUE(WritePly(dir + "/c.ply", c, binary).ok());
      auto ply = ReadPly(dir + "/c.ply");
      ASSERT_TRUE(ply.ok()) << ply.status().ToString();
      ExpectSame(c, *ply);
      ASSERT_TRUE(WritePcd(dir + "/c.pcd", c, binary).ok());
      auto pcd = ReadPcd(dir + "/c.pcd");
      ASSERT_TRUE(pcd.ok()) << pcd.status().ToString();
      ExpectSame(c, *pcd);
    }
  }
}

TEST(PointCloudIo, DamagedFilesAreErrors) {
  const std::string dir = testing::MakeTempDir();
  ASSERT_TRUE(WritePly(dir + "/c.ply", Sample(true), true).ok());
  auto bytes = ReadFileToString(dir + "/c.ply");
  ASSERT_TRUE(WriteFileAtomically(dir + "/cut.ply", bytes->substr(0, bytes->size() - 10)).ok());
  auto cut = ReadPly(dir + "/cut.ply");
  ASSERT_FALSE(cut.ok());
  EXPECT_NE(cut.status().message().find("cut.ply"), std::string::npos);
  ASSERT_TRUE(WriteFileAtomically(dir + "/no.ply", "not a ply").ok());
  EXPECT_FALSE(ReadPly(dir + "/no.ply").ok());
  ASSERT_TRUE(WriteFileAtomically(dir + "/z.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 1\nDATA binary_compressed\n").ok());
  auto z = ReadPcd(dir + "/z.pcd");
  ASSERT_FALSE(z.ok());
  EXPECT_NE(z.status().message().find("binary_compressed"), std::string::npos);
  PointCloud bad = Sample(false);
  bad.colors.resize(3);
  EXPECT_FALSE(WritePly(dir + "/bad.ply", bad).ok());
  EXPECT_FALSE(ReadPointCloud(dir + "/c.xyz").ok());
}

TEST(DepthExr, RoundTripKeepsFloatsAndNans) {
  const std::string dir = testing::MakeTempDir();
  DepthImage d;
  d.width = 320;
  d.height = 240;
  for (int i = 0; i < d.width * d.height; ++i) d.depth.push_back(i % 17 == 0 ? NAN : 0.1f + 0.001f * i);
  ASSERT_TRUE(WriteDepthExr(dir + "/d.exr", d).ok());
  auto back = ReadDepthExr(dir + "/d.exr");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->width, 320);
  ASSERT_EQ(back->height, 240);
  for (size_t i = 0; i < d.depth.size(); ++i) {
    if (std::isnan(d.depth[i])) {
      EXPECT_TRUE(std::isnan(back->depth[i]));
    } else {
      EXPECT_EQ(back->depth[i], d.depth[i]);
    }
  }
  ASSERT_TRUE(WriteFileAtomically(dir + "/x.exr", "garbage").ok());
  auto bad = ReadDepthExr(dir + "/x.exr");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("x.exr"), std::string::npos);
  EXPECT_FALSE(WriteDepthExr(dir + "/e.exr", DepthImage{2, 2, {1.0f}}).ok());
}

}  // namespace
}  // namespace omni::formats
