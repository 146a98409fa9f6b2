#include "omni/core/remap.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace omni {
namespace {

// Bilinear interpolation in double, taps off the image counting as 0 (BORDER_CONSTANT).
double Exact(const cv::Mat& src, double x, double y) {
  if (!std::isfinite(x) || !std::isfinite(y)) return 0;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double a = x - x0, b = y - y0;
  auto at = [&](int u, int v) -> double { return u >= 0 && v >= 0 && u < src.cols && v < src.rows ? src.at<uint8_t>(v, u) : 0.0; };
  return (1 - b) * ((1 - a) * at(x0, y0) + a * at(x0 + 1, y0)) + b * ((1 - a) * at(x0, y0 + 1) + a * at(x0 + 1, y0 + 1));
}

// The largest steps between horizontal and between vertical neighbours (taps off the image: 0)
// around position (x, y): the bilinear value's slope per px along each axis is at most these.
std::pair<double, double> LocalSteps(const cv::Mat& src, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  auto at = [&](int u, int v) -> double { return u >= 0 && v >= 0 && u < src.cols && v < src.rows ? src.at<uint8_t>(v, u) : 0.0; };
  double sx = 0, sy = 0;
  for (int v = y0 - 1; v <= y0 + 2; ++v) {
    for (int u = x0 - 1; u <= x0 + 2; ++u) {
      sx = std::max(sx, std::abs(at(u + 1, v) - at(u, v)));
      sy = std::max(sy, std::abs(at(u, v + 1) - at(u, v)));
    }
  }
  return {sx, sy};
}

// Output size of the cases: not a multiple of 8 wide, so both the vector loop and its scalar tail run.
constexpr int kOutW = 163, kOutH = 120;

struct Case {
  cv::Mat src, mx, my;
};

// A fisheye-like warp of a w x h source into a kOutW x kOutH output: a smooth map that runs over and
// past every border (positions from -3 to size + 3), so every path of the table is exercised.
Case MakeCase(int w, int h, bool smooth, uint32_t seed) {
  std::mt19937 rng(seed);
  Case c;
  c.src = cv::Mat(h, w, CV_8UC1);
  if (smooth) {
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) c.src.at<uint8_t>(v, u) = static_cast<uint8_t>(127.5 + 120 * std::sin(u * 0.05 + v * 0.03) * std::cos(v * 0.04));
    }
  } else {
    cv::randu(c.src, 0, 256);
  }
  c.mx = cv::Mat(kOutH, kOutW, CV_32FC1), c.my = cv::Mat(kOutH, kOutW, CV_32FC1);
  std::uniform_real_distribution<double> jitter(-0.5, 0.5);
  for (int v = 0; v < kOutH; ++v) {
    for (int u = 0; u < kOutW; ++u) {
      const double s = u / (kOutW - 1.0), t = v / (kOutH - 1.0);
      c.mx.at<float>(v, u) = static_cast<float>(-3 + (w + 6) * (s + 0.05 * std::sin(6 * t)) + jitter(rng));
      c.my.at<float>(v, u) = static_cast<float>(-3 + (h + 6) * (t + 0.05 * std::sin(5 * s)) + jitter(rng));
    }
  }
  return c;
}

cv::Mat Apply(const RemapTable& t, const cv::Mat& src) {
  cv::Mat out(t.out_height(), t.out_width(), CV_8UC1, cv::Scalar(77));
  t.Apply(src.data, src.step, out.data, out.step);
  return out;
}

// Every output pixel against bilinear interpolation in double at the unquantised position. The
// positions are quantised to 1/128 px (at most 1/256 px off per axis), which moves a bilinear value
// by at most 1/256 of the largest step between neighbouring taps per axis, plus 0.5 for rounding
// to an integer: a bound per pixel (about 0.6 inside the smooth image, up to 2.5 on noise and at
// the zero border).
TEST(RemapTable, MatchesExactBilinearInterpolationWithZeroBorder) {
  for (const bool smooth : {true, false}) {
    for (const auto& [w, h] : {std::pair{640, 360}, std::pair{97, 61}}) {
      const Case c = MakeCase(w, h, smooth, 7);
      Result<RemapTable> t = RemapTable::Create(w, h, kOutW, kOutH, c.mx.ptr<float>(), c.my.ptr<float>());
      ASSERT_TRUE(t.ok()) << t.status().ToString();
      const cv::Mat out = Apply(*t, c.src);
      double worst = 0;  // Error over the pixel's bound.
      int edge = 0, empty = 0;
      for (int v = 0; v < kOutH; ++v) {
        for (int u = 0; u < kOutW; ++u) {
          const double x = c.mx.at<float>(v, u), y = c.my.at<float>(v, u);
          const auto [sx, sy] = LocalSteps(c.src, x, y);
          worst = std::max(worst, std::abs(out.at<uint8_t>(v, u) - Exact(c.src, x, y)) - (0.5 + (sx + sy) / 256 + 1e-9));
          edge += (x > -1 && x < 0) || (y > -1 && y < 0) || (x > w - 1 && x < w) || (y > h - 1 && y < h);
          empty += x <= -1 || y <= -1 || x >= w || y >= h;
        }
      }
      EXPECT_LE(worst, 0) << (smooth ? "smooth " : "noise ") << w << "x" << h;
      EXPECT_GT(edge, 20);  // The checked path ran, and the empty one.
      EXPECT_GT(empty, 20);
    }
  }
}

// The peer: cv::remap on the same float positions (it quantises them to 1/32 px, at most 1/64 px
// off). Nearer to the exact values than it on average, and within both quantisations of it.
TEST(RemapTable, AgreesWithOpenCvRemapAndIsCloserToExact) {
  const Case c = MakeCase(640, 360, true, 11);
  Result<RemapTable> t = RemapTable::Create(640, 360, kOutW, kOutH, c.mx.ptr<float>(), c.my.ptr<float>());
  ASSERT_TRUE(t.ok());
  const cv::Mat ours = Apply(*t, c.src);
  cv::Mat cv_out;
  cv::remap(c.src, cv_out, c.mx, c.my, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  double ours_err = 0, cv_err = 0, worst_diff = 0;
  for (int v = 0; v < kOutH; ++v) {
    for (int u = 0; u < kOutW; ++u) {
      const double e = Exact(c.src, c.mx.at<float>(v, u), c.my.at<float>(v, u));
      const auto [sx, sy] = LocalSteps(c.src, c.mx.at<float>(v, u), c.my.at<float>(v, u));
      ours_err += std::abs(ours.at<uint8_t>(v, u) - e);
      cv_err += std::abs(cv_out.at<uint8_t>(v, u) - e);
      const double bound = 1.0 + (sx + sy) * (1.0 / 256 + 1.0 / 64) + 1e-9;  // Both roundings, both quantisations.
      worst_diff = std::max(worst_diff, std::abs(double(ours.at<uint8_t>(v, u)) - cv_out.at<uint8_t>(v, u)) - bound);
    }
  }
  std::printf("mean error against exact: ours %.4f, cv::remap %.4f; worst difference over its bound %.2f\n", ours_err / (kOutW * kOutH),
              cv_err / (kOutW * kOutH), worst_diff);
  EXPECT_LT(ours_err, cv_err);
  EXPECT_LE(worst_diff, 0);
}

TEST(RemapTable, BordersStepsAndPositionsWithoutSource) {
  cv::Mat src(4, 5, CV_8UC1);
  for (int i = 0; i < 20; ++i) src.data[i] = static_cast<uint8_t>(10 * i + 5);
  // In a wider buffer: rows 8 bytes apart.
  cv::Mat padded(4, 8, CV_8UC1, cv::Scalar(255));
  src.copyTo(padded(cv::Rect(0, 0, 5, 4)));
  const cv::Mat view = padded(cv::Rect(0, 0, 5, 4));
  const float nan = std::nanf("");
  const std::vector<float> mx = {0, 4, 4, -0.5f, 2.5f, -1, nan, 1.25f}, my = {0, 3, 0, 1, 3.5f, 0, 0, 2.75f};
  Result<RemapTable> t = RemapTable::Create(5, 4, 8, 1, mx.data(), my.data());
  ASSERT_TRUE(t.ok());
  cv::Mat out(1, 8, CV_8UC1, cv::Scalar(77));
  t->Apply(view.data, view.step, out.data, out.step);
  for (int u = 0; u < 8; ++u) EXPECT_NEAR(out.at<uint8_t>(0, u), Exact(src, mx[u], my[u]), 0.5 + 1e-9) << "pixel " << u;
  EXPECT_EQ(out.at<uint8_t>(0, 1), src.at<uint8_t>(3, 4));  // The last pixel, exactly.
  EXPECT_EQ(out.at<uint8_t>(0, 5), 0);                      // -1: no source.
  EXPECT_EQ(out.at<uint8_t>(0, 6), 0);                      // NaN.
  EXPECT_NEAR(t->Source(7, 0).x(), 1.25, 1e-6);
  EXPECT_NEAR(t->Source(3, 0).x(), -0.5, 1e-6);
  EXPECT_TRUE(std::isnan(t->Source(5, 0).x()));
  EXPECT_FALSE(RemapTable::Create(1, 4, 8, 1, mx.data(), my.data()).ok());
  EXPECT_FALSE(RemapTable::Create(5, 4, 0, 1, mx.data(), my.data()).ok());
}

}  // namespace
}  // namespace omni
