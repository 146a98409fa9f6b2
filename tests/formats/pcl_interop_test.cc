// Point clouds that PCL writes (its own PCD and PLY writers: ascii, binary, binary_compressed,
// organized with NaN holes) read back to the same points, and PCL reads what OmniKit writes.
// PCL is independent of OmniKit's code: this is the check against the tool most clouds come from.
#include <gtest/gtest.h>

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

#include <cmath>

#include "omni/formats/pointcloud_io.h"
#include "test_data.h"

namespace omni::formats {
namespace {

// An organized 8 x 6 cloud (as a depth camera gives), every seventh point a hole.
pcl::PointCloud<pcl::PointXYZRGBNormal> Organized() {
  pcl::PointCloud<pcl::PointXYZRGBNormal> c(8, 6);
  for (int i = 0; i < 48; ++i) {
    auto& p = c[i];
    p.x = 0.1f * i;
    p.y = -0.25f * (i % 8);
    p.z = 1.0f + 0.01f * i;
    if (i % 7 == 3) p.x = p.y = p.z = std::numeric_limits<float>::quiet_NaN();
    p.r = static_cast<uint8_t>(5 * i);
    p.g = static_cast<uint8_t>(255 - i);
    p.b = static_cast<uint8_t>(i);
    p.normal_x = 0;
    p.normal_y = 0.6f;
    p.normal_z = 0.8f;
    p.curvature = 0.5f;
  }
  c.is_dense = false;
  c.sensor_origin_ = Eigen::Vector4f(1, 2, 3, 0);
  return c;
}

TEST(PclInterop, ReadsWhatPclWrites) {
  const std::string dir = testing::MakeTempDir();
  const auto pcl_cloud = Organized();
  pcl::PCDWriter writer;
  ASSERT_EQ(writer.writeBinaryCompressed(dir + "/z.pcd", pcl_cloud), 0);
  ASSERT_EQ(writer.writeBinary(dir + "/b.pcd", pcl_cloud), 0);
  ASSERT_EQ(writer.writeASCII(dir + "/a.pcd", pcl_cloud, 9), 0);
  ASSERT_EQ(pcl::io::savePLYFileBinary(dir + "/b.ply", pcl_cloud), 0);
  ASSERT_EQ(pcl::io::savePLYFileASCII(dir + "/a.ply", pcl_cloud), 0);
  for (const char* name : {"z.pcd", "b.pcd", "a.pcd", "b.ply", "a.ply"}) {
    SCOPED_TRACE(name);
    PointCloudFileInfo info;
    auto c = ReadPointCloud(dir + "/" + name, &info);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    // PCL writes the whole organized grid, holes included; the reader drops and counts them.
    const size_t holes = 7;  // i % 7 == 3 for i < 48.
    EXPECT_EQ(info.dropped_invalid, holes);
    ASSERT_EQ(c->size(), 48u - holes);
    if (info.format == "pcd") {
      EXPECT_EQ(info.width, 8u);
      EXPECT_EQ(info.height, 6u);
      EXPECT_EQ(c->viewpoint[0], 1.0);
    }
    ASSERT_EQ(c->colors.size(), c->size());
    ASSERT_EQ(c->normals.size(), c->size());
    size_t k = 0;
    for (int i = 0; i < 48; ++i) {
      if (i % 7 == 3) continue;
      const auto& p = pcl_cloud[i];
      EXPECT_EQ(c->points[k], Eigen::Vector3f(p.x, p.y, p.z)) << i;
      EXPECT_EQ(c->colors[k], (std::array<uint8_t, 3>{p.r, p.g, p.b})) << i;
      EXPECT_EQ(c->normals[k], Eigen::Vector3f(p.normal_x, p.normal_y, p.normal_z)) << i;
      ++k;
    }
  }
}

TEST(PclInterop, PclReadsWhatOmniKitWrites) {
  const std::string dir = testing::MakeTempDir();
  PointCloud c;
  for (int i = 0; i < 1000; ++i) {
    c.points.emplace_back(std::sin(0.01f * i), 0.5f * std::cos(0.02f * i), 0.001f * i);
    c.colors.push_back({static_cast<uint8_t>(i % 256), static_cast<uint8_t>(i / 4), 7});
    c.normals.push_back(Eigen::Vector3f(1, i % 3, 2).normalized());
    c.scalars.push_back(0.5f * i);
  }
  c.scalar_name = "error_m";
  for (const auto& [name, compressed, binary] :
       {std::tuple{"z.pcd", true, true}, std::tuple{"b.pcd", false, true}, std::tuple{"a.pcd", false, false},
        std::tuple{"b.ply", false, true}, std::tuple{"a.ply", false, false}}) {
    SCOPED_TRACE(name);
    PointCloudWriteOptions o;
    o.binary = binary;
    o.pcd_compressed = compressed;
    const std::string path = dir + "/" + name;
    ASSERT_TRUE(WritePointCloud(path, c, o).ok());
    pcl::PointCloud<pcl::PointXYZRGBNormal> back;
    const bool ply = std::string(name).find(".ply") != std::string::npos;
    ASSERT_EQ(ply ? pcl::io::loadPLYFile(path, back) : pcl::io::loadPCDFile(path, back), 0);
    ASSERT_EQ(back.size(), c.size());
    for (size_t i = 0; i < c.size(); ++i) {
      EXPECT_EQ(Eigen::Vector3f(back[i].x, back[i].y, back[i].z), c.points[i]) << i;
      EXPECT_EQ((std::array<uint8_t, 3>{back[i].r, back[i].g, back[i].b}), c.colors[i]) << i;
      EXPECT_EQ(Eigen::Vector3f(back[i].normal_x, back[i].normal_y, back[i].normal_z), c.normals[i]) << i;
    }
    // The scalar field by name, through PCL's generic cloud.
    pcl::PCLPointCloud2 blob;
    ASSERT_EQ(ply ? pcl::io::loadPLYFile(path, blob) : pcl::io::loadPCDFile(path, blob), 0);
    bool found = false;
    for (const auto& f : blob.fields) found |= f.name == "error_m";
    EXPECT_TRUE(found);
  }
}

}  // namespace
}  // namespace omni::formats
