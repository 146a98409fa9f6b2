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
      {"target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpaceing: 0.3\n", "tagSpacing"},  // Missing.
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

#include <opencv2/core.hpp>
#include <regex>

#include "omni/calibration/detector.h"
#include "omni/calibration/target_print.h"

namespace omni::calibration {
namespace {

// What a flat scan of the printed page would be: the vector rectangles filled at `ppc` pixels per
// tag cell, white around them. *origin_px: the target frame's origin (pixel centres at integers).
cv::Mat ScanOf(const CalibrationTarget& t, int ppc, Eigen::Vector2d* origin_px, double* m_per_px) {
  auto rects = TargetRectangles(t);
  EXPECT_TRUE(rects.ok());
  auto page = TargetPageOf(t, 0.02);
  EXPECT_TRUE(page.ok());
  *m_per_px = (t.type == TargetType::kAprilGrid ? t.tag_size_m / 10 : t.row_spacing_m / 10) / ppc;
  const int w = static_cast<int>(std::lround((page->x1 - page->x0) / *m_per_px)), h = static_cast<int>(std::lround((page->y1 - page->y0) / *m_per_px));
  cv::Mat img(h, w, CV_8UC1, cv::Scalar(255));
  // The target frame's origin on a pixel edge, so that every cell edge is one (cells are whole pixels).
  const double ox = std::round(-page->x0 / *m_per_px), oy = std::round(page->y1 / *m_per_px);
  *origin_px = Eigen::Vector2d(ox - 0.5, oy - 0.5);
  for (const TargetRect& r : *rects) {
    const int x0 = static_cast<int>(std::lround(ox + r.x0 / *m_per_px)), x1 = static_cast<int>(std::lround(ox + r.x1 / *m_per_px));
    const int y0 = static_cast<int>(std::lround(oy - r.y1 / *m_per_px)), y1 = static_cast<int>(std::lround(oy - r.y0 / *m_per_px));
    img(cv::Rect(x0, y0, x1 - x0, y1 - y0)).setTo(0);
  }
  return img;
}

// The printed target is the target the detector and the calibration expect: a scan of the vector
// art gives every tag with Kalibr's ids and every corner where CalibrationTarget::Point puts it
// (at the scan's scale), for the shipped grids; and it is the picture the simulator renders.
TEST(TargetPrint, AScanOfThePrintIsDetectedWithEveryCornerInPlace) {
  for (const char* file : {"hw/targets/aprilgrid_6x6.yaml", "hw/targets/aprilgrid_a4.yaml"}) {
    auto t = CalibrationTarget::Load(file);
    ASSERT_TRUE(t.ok()) << t.status().ToString();
    Eigen::Vector2d origin;
    double mpp = 0;
    const cv::Mat scan = ScanOf(*t, 6, &origin, &mpp);
    auto obs = DetectTarget(*t, scan);
    ASSERT_TRUE(obs.ok()) << obs.status().ToString();
    EXPECT_EQ(obs->tags, t->NumTags()) << file;
    ASSERT_EQ(static_cast<int>(obs->ids.size()), t->NumPoints()) << file;
    double worst = 0;
    for (size_t i = 0; i < obs->ids.size(); ++i) {
      const Eigen::Vector3d p = t->Point(obs->ids[i]);
      const Eigen::Vector2d want = origin + Eigen::Vector2d(p.x(), -p.y()) / mpp;
      worst = std::max(worst, (obs->corners[i] - want).norm());
    }
    EXPECT_LT(worst, 0.1) << file << ": corners off by up to " << worst << " px (a cell is 6 px)";
  }
  // The same ink as the simulator's raster of the target (RenderTargetImage, same scale), but for
  // pixels on the rounding boundary.
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  Result<TargetImage> raster = RenderTargetImage(t, 6, 0);
  ASSERT_TRUE(raster.ok());
  Eigen::Vector2d origin;
  double mpp = 0;
  const cv::Mat scan = ScanOf(t, 6, &origin, &mpp);
  int differ = 0, n = 0;
  for (int y = 0; y < raster->height; ++y) {
    for (int x = 0; x < raster->width; ++x) {
      const Eigen::Vector2d target_m = (Eigen::Vector2d(x, y) - raster->origin_px) * raster->metres_per_pixel;
      const Eigen::Vector2d s = origin + target_m / mpp;
      const int sx = static_cast<int>(std::lround(s.x())), sy = static_cast<int>(std::lround(s.y()));
      if (sx < 0 || sy < 0 || sx >= scan.cols || sy >= scan.rows) continue;
      ++n;
      differ += (scan.at<uint8_t>(sy, sx) == 0) != (raster->pixels[static_cast<size_t>(y) * raster->width + x] == 0);
    }
  }
  EXPECT_GT(n, 100000);
  EXPECT_LT(differ, n / 1000) << differ << " of " << n << " pixels differ";
}

// The files: an SVG whose size is the page's in millimetres with one rect per black rectangle, and
// a PDF whose cross-reference table points at its objects (what a reader checks first), sized in
// points; the caption says to print at 100% and what a tag must measure.
TEST(TargetPrint, SvgAndPdfAreTrueToScaleAndWellFormed) {
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  auto rects = TargetRectangles(t);
  ASSERT_TRUE(rects.ok());
  auto page = TargetPageOf(t, 0.02);
  ASSERT_TRUE(page.ok());
  // 6 tags of 88 mm and 5 gaps of 26.4 mm, the outer gap squares (26.4 mm) and 20 mm of margin each side.
  EXPECT_NEAR(page->x1 - page->x0, 6 * 0.088 + 5 * 0.0264 + 0.0264 * 2 + 0.04, 1e-9);
  auto svg = TargetSvg(t);
  ASSERT_TRUE(svg.ok());
  const std::regex size("width=\"([0-9.]+)mm\" height=\"([0-9.]+)mm\"");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(*svg, m, size));
  EXPECT_NEAR(std::stod(m[1]), 1e3 * (page->x1 - page->x0), 1e-3);
  EXPECT_NEAR(std::stod(m[2]), 1e3 * (page->y1 - page->y0), 1e-3);
  size_t count = 0;
  for (size_t at = svg->find("<rect"); at != std::string::npos; at = svg->find("<rect", at + 1)) ++count;
  EXPECT_EQ(count, rects->size() + 1);  // And the white background.
  EXPECT_NE(svg->find("Print at 100%"), std::string::npos);
  EXPECT_NE(svg->find("88.0 mm"), std::string::npos);

  auto pdf = TargetPdf(t);
  ASSERT_TRUE(pdf.ok());
  ASSERT_EQ(pdf->rfind("%PDF-1.4", 0), 0u);
  const size_t sx = pdf->rfind("startxref\n");
  ASSERT_NE(sx, std::string::npos);
  const size_t xref = std::stoul(pdf->substr(sx + 10));
  ASSERT_EQ(pdf->compare(xref, 4, "xref"), 0);
  for (int obj = 1; obj <= 5; ++obj) {
    const size_t entry = xref + std::string("xref\n0 6\n").size() + 20 * obj;  // Each entry is 20 bytes.
    const size_t offset = std::stoul(pdf->substr(entry, 10));
    EXPECT_EQ(pdf->compare(offset, std::to_string(obj).size() + 6, std::to_string(obj) + " 0 obj"), 0) << obj;
  }
  const std::regex box("/MediaBox \\[0 0 ([0-9.]+) ([0-9.]+)\\]");
  ASSERT_TRUE(std::regex_search(*pdf, m, box));
  EXPECT_NEAR(std::stod(m[1]), (page->x1 - page->x0) / 0.0254 * 72, 0.01);
  // One "re" per rectangle in the content stream.
  size_t re = 0;
  for (size_t at = pdf->find(" re\n"); at != std::string::npos; at = pdf->find(" re\n", at + 1)) ++re;
  EXPECT_EQ(re, rects->size());
  EXPECT_FALSE(TargetPageOf(t, -1).ok());
}

}  // namespace
}  // namespace omni::calibration
