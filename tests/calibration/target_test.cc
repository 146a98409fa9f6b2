#include "omni/calibration/target.h"

#include <gtest/gtest.h>

#include <fstream>

#include "test_data.h"

namespace omni::calibration {
namespace {

std::string Write(const std::string& name, const std::string& text) {
  const std::string path = testing::MakeTempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(Target, LoadsKalibrAndBasaltAprilGrids) {
  const std::string kalibr = testing::SharedData("calibrations/t265_kalibr_omni_radtan_whyscience/apriltags.yaml");
  const std::string basalt = testing::SharedData("calibrations/basalt_json/aprilgrid_6x6.json");
  if (!testing::PathExists(kalibr) || !testing::PathExists(basalt)) GTEST_SKIP() << "../shared/data/calibrations absent";
  Result<CalibrationTarget> k = CalibrationTarget::Load(kalibr);
  ASSERT_TRUE(k.ok()) << k.status().ToString();
  EXPECT_EQ(k->type, TargetType::kAprilGrid);
  EXPECT_EQ(k->tag_rows, 6);
  EXPECT_EQ(k->tag_cols, 6);
  EXPECT_DOUBLE_EQ(k->tag_size_m, 0.042);
  EXPECT_DOUBLE_EQ(k->tag_spacing, 0.3);
  Result<CalibrationTarget> b = CalibrationTarget::Load(basalt);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_DOUBLE_EQ(b->tag_size_m, 0.088);
  EXPECT_EQ(b->NumPoints(), 144);
}

TEST(Target, KalibrCornerNumbering) {
  // Kalibr's layout for 2 x 2 tags of 1 m, spacing 0.5: points row by row from the bottom-left,
  // x = col/2 * 1.5 + col%2 * 1.
  CalibrationTarget t;
  t.tag_rows = t.tag_cols = 2;
  t.tag_size_m = 1.0;
  t.tag_spacing = 0.5;
  ASSERT_EQ(t.NumPoints(), 16);
  EXPECT_EQ(t.Point(0), Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(t.Point(1), Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(t.Point(2), Eigen::Vector3d(1.5, 0, 0));
  EXPECT_EQ(t.Point(3), Eigen::Vector3d(2.5, 0, 0));
  EXPECT_EQ(t.Point(4), Eigen::Vector3d(0, 1, 0));
  EXPECT_EQ(t.Point(13), Eigen::Vector3d(1, 2.5, 0));
  // Tag 3 (top right) owns points 10, 11, 15, 14: bottom-left, bottom-right, top-right, top-left.
  EXPECT_EQ(t.TagCorners(3), (std::array<int, 4>{10, 11, 15, 14}));
  EXPECT_EQ(t.TagCorners(0), (std::array<int, 4>{0, 1, 5, 4}));
  EXPECT_TRUE(t.Extent().isApprox(Eigen::Vector2d(2.5, 2.5)));
}

TEST(Target, LoadsCheckerboardAndRoundTrips) {
  const std::string path = Write("cb.yaml", "target_type: 'checkerboard'\ntargetCols: 6\ntargetRows: 7\nrowSpacingMeters: 0.06\ncolSpacingMeters: 0.05\n");
  Result<CalibrationTarget> t = CalibrationTarget::Load(path);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(t->type, TargetType::kCheckerboard);
  EXPECT_EQ(t->NumPoints(), 42);
  EXPECT_TRUE(t->Point(7).isApprox(Eigen::Vector3d(0.05, 0.06, 0)));
  const std::string out = testing::MakeTempDir() + "/again.yaml";
  ASSERT_TRUE(t->SaveKalibr(out).ok());
  Result<CalibrationTarget> again = CalibrationTarget::Load(out);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->rows, 7);
  EXPECT_DOUBLE_EQ(again->col_spacing_m, 0.05);
}

TEST(Target, BadFilesNameTheKey) {
  struct Case {
    std::string text, expect;
  };
  const Case cases[] = {
      {"target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpaceing: 0.3\n", "tagSpacing"},   // Missing.
      {"target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\ncolour: red\n", "unknown key 'colour'"},
      {"target_type: 'aprilgrid'\ntagCols: 6.5\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\n", "tagCols"},
      {"target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: -1\ntagSpacing: 0.3\n", "tagSize"},
      {"target_type: 'circlegrid'\n", "circlegrid"},
      {"{\"tagCols\": 6, \"tagRows\": 6, \"tagSize\": \"big\", \"tagSpacing\": 0.3}", "tagSize"},
      {"{\"tagCols\": 6,", "JSON"},
  };
  for (const Case& c : cases) {
    const std::string path = Write("t.yaml", c.text);
    Result<CalibrationTarget> t = CalibrationTarget::Load(path);
    ASSERT_FALSE(t.ok()) << c.text;
    EXPECT_NE(t.status().message().find(path), std::string::npos) << t.status().message();
    EXPECT_NE(t.status().message().find(c.expect), std::string::npos) << t.status().message();
  }
  EXPECT_FALSE(CalibrationTarget::Load("/nonexistent/target.yaml").ok());
}

TEST(Target, PictureHasTheTagsWhereThePointsAre) {
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  Result<TargetImage> img = RenderTargetImage(t, 8);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  auto at = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector2d px = img->origin_px + Eigen::Vector2d(p.x(), -p.y()) / img->metres_per_pixel;
    return img->pixels[static_cast<size_t>(std::lround(px.y())) * img->width + std::lround(px.x())];
  };
  const double cell = t.tag_size_m / 10;
  for (int tag = 0; tag < t.NumTags(); ++tag) {
    const Eigen::Vector3d bl = t.Point(t.TagCorners(tag)[0]);
    EXPECT_EQ(at(bl + Eigen::Vector3d(0.5 * cell, 0.5 * cell, 0)), 0) << tag;     // Inside the black border.
    EXPECT_EQ(at(bl + Eigen::Vector3d(-0.5 * cell, 0.5 * cell, 0)), 255) << tag;  // The white gap beside it.
    EXPECT_EQ(at(bl + Eigen::Vector3d(-0.5 * cell, -0.5 * cell, 0)), 0) << tag;   // The gap square at the corner.
  }
}

}  // namespace
}  // namespace omni::calibration
