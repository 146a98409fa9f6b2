// Cloud metrics on a synthetic room (planes sampled every 5 cm around the origin): identity, a
// known offset along the normals (bias sign and size), noise, partial coverage, cropping, and ICP
// recovering a known transform.
#include "omni/evaluation/cloud_metrics.h"

#include <gtest/gtest.h>

#include <random>

#include <nlohmann/json.hpp>

namespace omni::evaluation {
namespace {

// Floor z = -1.5, ceiling z = 1.5, walls x, y = +-4: the origin (the "sensor") is inside.
formats::PointCloud Room(double inward_offset = 0.0, double noise = 0.0, bool floor_only = false) {
  formats::PointCloud c;
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0.0, noise > 0 ? noise : 1.0);
  auto add = [&](Eigen::Vector3d p, const Eigen::Vector3d& inward) {
    p += inward * (inward_offset + (noise > 0 ? n(rng) : 0.0));
    c.points.push_back(p.cast<float>());
  };
  const double s = 0.05;
  for (double x = -4 + s / 2; x < 4; x += s) {
    for (double y = -4 + s / 2; y < 4; y += s) {
      add({x, y, -1.5}, Eigen::Vector3d::UnitZ());
      if (!floor_only) add({x, y, 1.5}, -Eigen::Vector3d::UnitZ());
    }
  }
  if (floor_only) return c;
  for (double t = -4 + s / 2; t < 4; t += s) {
    for (double z = -1.5 + s / 2; z < 1.5; z += s) {
      add({-4, t, z}, Eigen::Vector3d::UnitX());
      add({4, t, z}, -Eigen::Vector3d::UnitX());
      add({t, -4, z}, Eigen::Vector3d::UnitY());
      add({t, 4, z}, -Eigen::Vector3d::UnitY());
    }
  }
  return c;
}

TEST(CloudMetrics, IdenticalCloudsArePerfect) {
  const auto ref = Room();
  auto r = EvaluateCloud(ref, ref, {});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_LT(r->accuracy.max, 1e-6);
  EXPECT_DOUBLE_EQ(r->completeness, 1.0);
  EXPECT_LT(std::abs(r->bias.mean), 1e-6);
  EXPECT_EQ(r->outliers, 0u);
}

TEST(CloudMetrics, OffsetAlongTheNormalsIsTheBias) {
  const auto ref = Room();
  for (double offset : {0.02, -0.02}) {
    auto r = EvaluateCloud(ref, Room(offset), {});
    ASSERT_TRUE(r.ok());
    // Moved 2 cm towards the sensor (inward): bias +2 cm; outward: -2 cm. The grid spacing (5 cm)
    // exceeds the offset, so the nearest reference point is the point it came from (except along
    // the room's edges, where planes meet).
    EXPECT_NEAR(r->bias.median, offset, 1e-4) << offset;
    EXPECT_NEAR(r->accuracy.median, std::abs(offset), 1e-4);
    EXPECT_DOUBLE_EQ(r->completeness, 1.0);  // Every reference point has one within 5 cm.
  }
  CloudEvalOptions tight;
  tight.threshold_m = 0.01;
  auto r = EvaluateCloud(ref, Room(0.02), tight);
  EXPECT_LT(r->completeness, 0.01);
}

TEST(CloudMetrics, NoiseShowsInTheBiasSpread) {
  auto r = EvaluateCloud(Room(), Room(0.0, 0.01), {});
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->bias.mean, 0.0, 0.001);
  EXPECT_NEAR(r->bias.std, 0.01, 0.001);
}

TEST(CloudMetrics, PartialCoverageAndCropping) {
  const auto ref = Room();
  const auto floor = Room(0.0, 0.0, true);
  auto r = EvaluateCloud(ref, floor, {});
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->completeness, static_cast<double>(floor.size()) / ref.size(), 0.01);
  CloudEvalOptions crop;
  crop.max_range_m = 2.0;  // Only floor and ceiling within 2 m remain.
  auto c = EvaluateCloud(ref, ref, crop);
  ASSERT_TRUE(c.ok());
  EXPECT_LT(c->n_ref, ref.size() / 5);
  EXPECT_GT(c->n_ref, 1000u);
  CloudEvalOptions bad;
  bad.max_range_m = 0.1;
  EXPECT_FALSE(EvaluateCloud(ref, ref, bad).ok());
}

TEST(CloudMetrics, IcpRecoversAKnownTransform) {
  const auto ref = Room();
  const Eigen::Matrix3f R = Eigen::AngleAxisf(3.0f * static_cast<float>(M_PI) / 180, Eigen::Vector3f(0.2f, 0.3f, 1).normalized()).toRotationMatrix();
  const Eigen::Vector3f t(0.05f, -0.03f, 0.02f);
  formats::PointCloud moved = ref;
  for (auto& p : moved.points) p = R * p + t;
  CloudEvalOptions no_icp;
  auto before = EvaluateCloud(ref, moved, no_icp);
  ASSERT_TRUE(before.ok());
  EXPECT_GT(before->accuracy.mean, 0.02);
  CloudEvalOptions o;
  o.icp = true;
  auto r = EvaluateCloud(ref, moved, o);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->icp_converged);
  // T_icp undoes the motion: T_icp * [R t] = I.
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = R.cast<double>();
  M.topRightCorner<3, 1>() = t.cast<double>();
  const Eigen::Matrix4d residual = r->T_icp * M;
  const double trans_err = residual.topRightCorner<3, 1>().norm();
  EXPECT_LT(trans_err, 1e-3);
  const double rot_err = (residual.topLeftCorner<3, 3>() - Eigen::Matrix3d::Identity()).norm();
  EXPECT_LT(rot_err, 1e-3);
  EXPECT_LT(r->accuracy.mean, 0.002);
}

TEST(CloudMetrics, ColoredOutputAndJson) {
  auto r = EvaluateCloud(Room(), Room(0.03), {});
  ASSERT_TRUE(r.ok());
  const formats::PointCloud c = r->ColoredByError();
  EXPECT_EQ(c.colors.size(), c.size());
  EXPECT_EQ(c.scalars.size(), c.size());
  EXPECT_TRUE(c.Validate().ok());
  const std::string j = r->ToJson();
  for (const char* key : {"\"accuracy\"", "\"completeness\"", "\"bias\"", "\"p95\""}) EXPECT_NE(j.find(key), std::string::npos) << key;
  EXPECT_NE(r->ToHtml().find("<svg"), std::string::npos);
}

}  // namespace
}  // namespace omni::evaluation

namespace omni::evaluation {
namespace {

// The case: an estimate in another frame (the room as seen from a frame 0.5 m and 20 deg
// off: a VIO-posed cloud against the scene without --align-with). Most points are within the 1 m
// outlier distance, so the figures look like a poor cloud (mean error tenths of a metre, exit 0);
// now the result says that the clouds are probably in different frames and how to fix it, and
// names the alignment applied. The same cloud in the right frame, or merely noisy, does not warn.
TEST(CloudMetrics, CloudsInDifferentFramesAreNamed) {
  const auto ref = Room();
  formats::PointCloud moved = ref;
  const Eigen::Matrix3f R = Eigen::AngleAxisf(20 * M_PI / 180, Eigen::Vector3f::UnitZ()).toRotationMatrix();
  for (auto& p : moved.points) p = R * p + Eigen::Vector3f(0.5, -0.3, 0.1);
  CloudEvalOptions o;
  o.ref_path = "scene.ply";
  o.est_path = "cloud.ply";
  auto r = EvaluateCloud(ref, moved, o);
  ASSERT_TRUE(r.ok());
  EXPECT_LT(r->near_fraction, kMinNearFraction);
  ASSERT_EQ(r->options.warnings.size(), 1u) << r->ToText();
  EXPECT_NE(r->options.warnings[0].find("different frames"), std::string::npos);
  EXPECT_NE(r->options.warnings[0].find("--align-with"), std::string::npos);
  const std::string text = r->ToText();
  EXPECT_NE(text.find("estimate cloud.ply against reference scene.ply, alignment: none"), std::string::npos) << text;
  EXPECT_NE(r->ToHtml().find("different frames"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(r->ToJson());
  EXPECT_EQ(j["alignment"], "none");
  EXPECT_EQ(j["warnings"].size(), 1u);

  auto same = EvaluateCloud(ref, Room(0.0, 0.01), o);  // 1 cm noise: a fine cloud.
  ASSERT_TRUE(same.ok());
  EXPECT_TRUE(same->options.warnings.empty()) << same->ToText();
  EXPECT_GT(same->near_fraction, 0.9);
}

}  // namespace
}  // namespace omni::evaluation
