// PLY / PCD / OpenEXR round trips and damaged-file errors.
#include "omni/formats/pointcloud_io.h"

#include <gtest/gtest.h>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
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

TEST(PointCloudIo, PlyPcdAndLasRoundTrips) {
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
    // PCL's default: binary_compressed (LZF, one column per field).
    PointCloudWriteOptions compressed;
    compressed.pcd_compressed = true;
    ASSERT_TRUE(WritePointCloud(dir + "/z.pcd", c, compressed).ok());
    PointCloudFileInfo info;
    auto pcd = ReadPointCloud(dir + "/z.pcd", &info);
    ASSERT_TRUE(pcd.ok()) << pcd.status().ToString();
    EXPECT_EQ(info.encoding, "binary_compressed");
    ExpectSame(c, *pcd);
    // LAS: 0.1 mm integer coordinates, 16-bit colours; no normals or scalar (intensity 0 comes back).
    ASSERT_TRUE(WritePointCloud(dir + "/c.las", c).ok());
    auto las = ReadPointCloud(dir + "/c.las", &info);
    ASSERT_TRUE(las.ok()) << las.status().ToString();
    EXPECT_EQ(info.encoding, attributes ? "1.2 format 2" : "1.2 format 0");
    ASSERT_EQ(las->size(), c.size());
    for (size_t i = 0; i < c.size(); ++i) {
      EXPECT_LE((las->points[i] - c.points[i]).cwiseAbs().maxCoeff(), 0.5e-4 + 2e-6) << i;  // Half the resolution + float.
      if (attributes) {
        EXPECT_EQ(las->colors[i], c.colors[i]);
      }
    }
  }
}

TEST(Lzf, RoundTripsAndRejectsDamage) {
  std::mt19937 rng(3);
  for (size_t n : {size_t{0}, size_t{1}, size_t{2}, size_t{3}, size_t{40}, size_t{9000}, size_t{200000}}) {
    std::string text(n, '\0');
    for (size_t i = 0; i < n; ++i) text[i] = static_cast<char>(i % 1000 < 500 ? rng() % 256 : "abcabd"[i % 6]);  // Noise, then repeats.
    const std::string packed = LzfCompress(text);
    auto back = LzfDecompress(packed, n);
    ASSERT_TRUE(back.ok()) << n << " " << back.status().ToString();
    EXPECT_EQ(*back, text) << n;
    if (n == 200000) {
      EXPECT_LT(packed.size(), n * 0.8);  // Half the input repeats: it must shrink.
      EXPECT_FALSE(LzfDecompress(packed, n - 1).ok());
      EXPECT_FALSE(LzfDecompress(packed, n + 1).ok());
      EXPECT_FALSE(LzfDecompress(packed.substr(0, packed.size() / 2), n).ok());
    }
  }
  EXPECT_FALSE(LzfDecompress(std::string("\x20\x05", 2), 10).ok());  // A reference before the start.
}

// PLY as other tools write it: big-endian doubles in another order, an extra property, a list in
// the vertex, an element before the vertices and faces after them (CloudCompare, Meshlab, Open3D).
TEST(PointCloudIo, PlyFromOtherTools) {
  std::string be =
      "ply\r\nformat binary_big_endian 1.0\r\ncomment made by hand\r\nobj_info test\r\n"
      "element camera 1\r\nproperty float view_px\r\nproperty list uchar int junk\r\n"
      "element vertex 3\r\nproperty double z\r\nproperty float scalar_Intensity\r\nproperty double x\r\nproperty double y\r\n"
      "property list uchar float extra\r\nproperty ushort red\r\nproperty ushort green\r\nproperty ushort blue\r\n"
      "element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n";
  auto put_be = [&be](auto v) {
    char b[sizeof(v)];
    std::memcpy(b, &v, sizeof(v));
    std::reverse(b, b + sizeof(v));
    be.append(b, sizeof(v));
  };
  put_be(1.5f);                      // camera.view_px
  put_be(uint8_t{2});                // camera.junk: 2 ints
  put_be(int32_t{7});
  put_be(int32_t{8});
  for (int i = 0; i < 3; ++i) {
    put_be(0.25 * i);                // z
    put_be(100.0f + i);              // scalar_Intensity
    put_be(1.0 + i);                 // x
    put_be(-2.0 - i);                // y
    put_be(uint8_t(i));              // extra: i floats
    for (int k = 0; k < i; ++k) put_be(9.0f);
    put_be(uint16_t(65535));         // red (16 bit)
    put_be(uint16_t(0));
    put_be(uint16_t(257 * 128));
  }
  put_be(uint8_t{3});                // face: 3 indices
  for (int k = 0; k < 3; ++k) put_be(int32_t(k));
  PointCloudFileInfo info;
  auto c = ParsePly("be.ply", be, &info);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(info.encoding, "binary_big_endian");
  ASSERT_EQ(c->size(), 3u);
  EXPECT_EQ(c->points[2], Eigen::Vector3f(3, -4, 0.5));
  EXPECT_EQ(c->scalar_name, "scalar_Intensity");
  EXPECT_EQ(c->scalars[1], 101.0f);
  ASSERT_EQ(c->colors.size(), 3u);
  EXPECT_EQ(c->colors[0], (std::array<uint8_t, 3>{255, 0, 128}));
  // The same in ASCII, with float colours (0..1) as Open3D writes them, and a NaN vertex (dropped, counted).
  const std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "property float red\nproperty float green\nproperty float blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "1 2 3 1 0 0.5\nnan 0 0 0 0 0\n4 5 6 0 1 0\n3 0 1 2\n";
  auto a = ParsePly("a.ply", ascii, &info);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_EQ(a->size(), 2u);
  EXPECT_EQ(info.dropped_invalid, 1u);
  EXPECT_EQ(a->points[1], Eigen::Vector3f(4, 5, 6));
  EXPECT_EQ(a->colors[0], (std::array<uint8_t, 3>{255, 0, 128}));
  // Errors name the file and what is wrong.
  auto cut = ParsePly("cut.ply", be.substr(0, be.size() - 10), &info);
  EXPECT_TRUE(cut.ok()) << "only the face is cut off, the vertices are whole";
  auto cut2 = ParsePly("cut2.ply", be.substr(0, be.size() - 40), &info);
  ASSERT_FALSE(cut2.ok());
  EXPECT_NE(cut2.status().message().find("cut2.ply: vertex 2 of 3 is cut off"), std::string::npos) << cut2.status().message();
  auto noxyz = ParsePly("n.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n", &info);
  ASSERT_FALSE(noxyz.ok());
  EXPECT_NE(noxyz.status().message().find("no x, y and z"), std::string::npos);
  auto huge = ParsePly("h.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000000\nproperty float x\nproperty float y\n"
                                "property float z\nend_header\n", &info);
  ASSERT_FALSE(huge.ok());  // A count the file cannot hold: an error, not an allocation.
}

// PCD as PCL writes it: an organized cloud (holes are NaN) with rgba before xyz, a COUNT 33 field,
// padding, a VIEWPOINT; ascii, binary and binary_compressed.
TEST(PointCloudIo, PcdFromPcl) {
  const int w = 4, h = 3;
  const std::string header = std::string("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n") +
                             "FIELDS rgba x y z fpfh _ intensity\nSIZE 4 4 4 4 4 1 2\nTYPE U F F F F U U\nCOUNT 1 1 1 1 33 3 1\n" +
                             fmt::format("WIDTH {}\nHEIGHT {}\nVIEWPOINT 1 2 3 1 0 0 0\nPOINTS {}\n", w, h, w * h);
  const size_t stride = 4 + 12 + 33 * 4 + 3 + 2;
  auto value = [](int i, int f) -> double {
    if (f == 1) return i % 5 == 0 ? std::nan("") : 0.5 * i;  // Every fifth point is a hole.
    if (f == 2) return -1.0 * i;
    if (f == 3) return 2.0 + i;
    return 0;
  };
  std::string binary(stride * w * h, '\0'), columns;
  std::string ascii;
  for (int i = 0; i < w * h; ++i) {
    char* r = &binary[i * stride];
    const uint32_t rgba = 0xFF000000u | (uint32_t(i * 10) << 16) | (uint32_t(255 - i) << 8) | uint32_t(i);
    std::memcpy(r, &rgba, 4);
    for (int k = 0; k < 3; ++k) {
      const float v = static_cast<float>(value(i, k + 1));
      std::memcpy(r + 4 + 4 * k, &v, 4);
    }
    const uint16_t intensity = static_cast<uint16_t>(1000 + i);
    std::memcpy(r + stride - 2, &intensity, 2);
    ascii += fmt::format("{} {} {} {}", rgba, value(i, 1), value(i, 2), value(i, 3));
    for (int k = 0; k < 33; ++k) ascii += " 0";
    ascii += fmt::format(" 0 0 0 {}\n", intensity);
  }
  // binary_compressed: field by field (every point's rgba, then every x, ...).
  const size_t sizes[] = {4, 4, 4, 4, 33 * 4, 3, 2};
  size_t at = 0;
  for (size_t f = 0; f < 7; ++f) {
    for (int i = 0; i < w * h; ++i) columns.append(&binary[i * stride + at], sizes[f]);
    at += sizes[f];
  }
  const std::string packed = LzfCompress(columns);
  std::string compressed(8, '\0');
  const uint32_t sz[2] = {static_cast<uint32_t>(packed.size()), static_cast<uint32_t>(columns.size())};
  std::memcpy(&compressed[0], sz, 8);
  compressed += packed;
  for (const auto& [mode, body] : {std::pair<std::string, std::string>{"ascii", ascii}, {"binary", binary}, {"binary_compressed", compressed}}) {
    SCOPED_TRACE(mode);
    PointCloudFileInfo info;
    auto c = ParsePcd("o.pcd", header + "DATA " + mode + "\n" + body, &info);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    EXPECT_EQ(info.width, 4u);
    EXPECT_EQ(info.height, 3u);
    EXPECT_EQ(info.dropped_invalid, 3u);  // Points 0, 5, 10.
    ASSERT_EQ(c->size(), 9u);
    EXPECT_EQ(c->points[0], Eigen::Vector3f(0.5, -1, 3));  // Point 1.
    EXPECT_EQ(c->colors[0], (std::array<uint8_t, 3>{10, 254, 1}));
    EXPECT_EQ(c->scalar_name, "intensity");  // fpfh has COUNT 33 and _ is padding: skipped.
    EXPECT_EQ(c->scalars[0], 1001.0f);
    EXPECT_EQ(c->viewpoint[0], 1.0);
    EXPECT_EQ(c->viewpoint[2], 3.0);
    // Cut off: an error that names the file, not fewer points.
    auto cut = ParsePcd("cut.pcd", header + "DATA " + mode + "\n" + body.substr(0, body.size() - 30), &info);
    ASSERT_FALSE(cut.ok()) << mode;
    EXPECT_NE(cut.status().message().find("cut.pcd"), std::string::npos) << cut.status().message();
  }
}

// LAS point formats 0-3 and 6-8 as the ASPRS specification lays them out, from a writer in this test.
std::string MakeLas(int minor, int format, const std::vector<Eigen::Vector3d>& pts, bool eight_bit_color) {
  const size_t sizes[] = {20, 28, 26, 34, 57, 63, 30, 36, 38};
  const size_t rgb_at[] = {0, 0, 20, 28, 0, 28, 30, 30, 30};
  const size_t header = minor >= 4 ? 375 : minor == 3 ? 235 : 227;
  const size_t vlr = 54 + 10;  // One VLR with 10 bytes of payload (a user's projection, say).
  const size_t record = sizes[format] + 3;  // Extra bytes per point, which readers skip.
  std::string s(header + vlr, '\0');
  auto put = [&s](size_t at, auto v) { std::memcpy(&s[at], &v, sizeof(v)); };
  std::memcpy(&s[0], "LASF", 4);
  s[24] = 1;
  s[25] = static_cast<char>(minor);
  put(94, uint16_t(header));
  put(96, uint32_t(header + vlr));
  put(100, uint32_t{1});
  put(104, uint8_t(format));
  put(105, uint16_t(record));
  put(107, uint32_t(minor >= 4 ? 0 : pts.size()));  // 1.4 with a format >= 6 leaves the legacy count 0.
  const double scale[3] = {0.001, 0.01, 0.0005};
  const double offset[3] = {std::floor(pts[0].x()), std::floor(pts[0].y()), std::floor(pts[0].z())};
  for (int k = 0; k < 3; ++k) {
    put(131 + 8 * k, scale[k]);
    put(155 + 8 * k, offset[k]);
  }
  if (minor >= 4) put(247, uint64_t(pts.size()));
  std::memcpy(&s[header + 2], "LASF_Projection", 15);
  put(header + 20, uint16_t{10});
  for (size_t i = 0; i < pts.size(); ++i) {
    std::string r(record, '\0');
    for (int k = 0; k < 3; ++k) {
      const int32_t v = static_cast<int32_t>(std::llround((pts[i][k] - offset[k]) / scale[k]));
      std::memcpy(&r[4 * k], &v, 4);
    }
    const uint16_t intensity = static_cast<uint16_t>(10 * i);
    std::memcpy(&r[12], &intensity, 2);
    if (rgb_at[format]) {
      const uint16_t c[3] = {uint16_t(eight_bit_color ? 200 : 200 * 256), uint16_t(eight_bit_color ? i : i * 256), 0};
      std::memcpy(&r[rgb_at[format]], c, 6);
    }
    s += r;
  }
  return s;
}

TEST(PointCloudIo, LasFormatsAndVersions) {
  const std::vector<Eigen::Vector3d> pts = {{12.345, -3.25, 1.0005}, {-20.5, 40.01, 3.5}, {0.001, 0.02, -1.0}};
  for (int minor : {2, 3, 4}) {
    for (int format : {0, 1, 2, 3, 6, 7, 8}) {
      if (format >= 6 && minor < 4) continue;
      for (bool eight : {false, true}) {
        SCOPED_TRACE(fmt::format("1.{} format {} {}", minor, format, eight ? "8-bit" : "16-bit"));
        PointCloudFileInfo info;
        auto c = ParseLas("t.las", MakeLas(minor, format, pts, eight), &info);
        ASSERT_TRUE(c.ok()) << c.status().ToString();
        ASSERT_EQ(c->size(), 3u);
        for (size_t i = 0; i < pts.size(); ++i) {
          for (int k = 0; k < 3; ++k) {
            const double resolution = k == 0 ? 0.001 : k == 1 ? 0.01 : 0.0005;  // The header's scale.
            EXPECT_LE(std::abs(c->points[i][k] - pts[i][k]), resolution / 2 + 1e-6) << i << " " << k;
          }
          EXPECT_EQ(c->scalars[i], 10.0f * i);
        }
        const bool rgb = format == 2 || format == 3 || format == 7 || format == 8;
        ASSERT_EQ(c->colors.size(), rgb ? 3u : 0u);
        if (rgb) {
          EXPECT_EQ(c->colors[2], (std::array<uint8_t, 3>{200, 2, 0}));
        }
      }
    }
  }
  // Survey coordinates (UTM) do not fit a float to the millimetre: read, with a warning that says so.
  PointCloudFileInfo info;
  auto utm = ParseLas("utm.las", MakeLas(2, 0, {{500001.234, 4000002.5, 101.25}}, false), &info);
  ASSERT_TRUE(utm.ok()) << utm.status().ToString();
  ASSERT_EQ(info.warnings.size(), 1u);
  EXPECT_NE(info.warnings[0].find("utm.las: coordinates up to 4000002.5 m"), std::string::npos) << info.warnings[0];
  // LAZ is refused with the way out; a header that promises more points than the file holds is an error.
  std::string laz = MakeLas(2, 3, pts, false);
  laz[104] = static_cast<char>(3 | 0x80);
  auto z = ParseLas("t.laz", laz);
  ASSERT_FALSE(z.ok());
  EXPECT_NE(z.status().message().find("las2las"), std::string::npos) << z.status().message();
  std::string cut = MakeLas(2, 0, pts, false);
  cut.resize(cut.size() - 5);
  auto c = ParseLas("cut.las", cut);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("cut.las: the header says 3 points, the file holds 2"), std::string::npos) << c.status().message();
  EXPECT_FALSE(ParseLas("x.las", "LASF").ok());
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
  EXPECT_NE(z.status().message().find("z.pcd"), std::string::npos) << z.status().message();
  auto laz = ReadPointCloud(dir + "/scan.laz");
  ASSERT_FALSE(laz.ok());
  EXPECT_NE(laz.status().message().find("LASzip"), std::string::npos);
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
