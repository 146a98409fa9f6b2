// The front end's pyramidal Lucas-Kanade (lucas_kanade.h) on a textured image moved by a known
// sub-pixel motion: its tracks must land on the truth at least as well as OpenCV's
// calcOpticalFlowPyrLK with the same window, levels and stopping rule, agree with it point by
// point, fail where OpenCV fails (windows off the image, a flat image), and give the same result
// on the portable code path as on the AVX2 one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "../../batch_vio/src/lucas_kanade.h"

namespace omni::vio::internal {
namespace {

constexpr int kW = 320, kH = 240;

// Blurred noise at two scales: corners everywhere, gradients of a few grey levels per px.
cv::Mat Texture(uint32_t seed) {
  cv::RNG rng(seed);
  cv::Mat fine(kH * 2, kW * 2, CV_32F), coarse(kH / 4, kW / 4, CV_32F);
  rng.fill(fine, cv::RNG::UNIFORM, 0, 255);
  rng.fill(coarse, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(fine, fine, cv::Size(0, 0), 2.5);
  cv::resize(coarse, coarse, fine.size(), 0, 0, cv::INTER_CUBIC);
  cv::Mat t = 0.6 * fine + 0.4 * coarse;
  cv::normalize(t, t, 10, 245, cv::NORM_MINMAX);
  return t;  // Twice the image's size: images are sampled from it.
}

// The image seen at time 0 and after a rotation by `angle` and a shift (dx, dy) px about the
// image centre; truth(p) maps a point of the first into the second.
struct Pair {
  cv::Mat a, b;
  cv::Matx23d A;  // b(A p) = a(p).
};

// The second image is the first moved by the linear map L about the image centre and shifted by
// (dx, dy), its brightness scaled by gain and offset.
Pair MakeWarpedPair(const cv::Matx22d& L, double dx, double dy, uint32_t seed, double gain = 1, double offset = 0) {
  const cv::Mat tex = Texture(seed);
  cv::Mat a32, b32;
  // Both images are sampled from the texture (bicubic, downscaled by 2), so neither is a bilinear
  // resampling of the other.
  const cv::Point2d c(kW / 2.0, kH / 2.0);
  const cv::Matx23d to_tex(2, 0, 0.5, 0, 2, 0.5);  // Image px -> texture px (centres).
  cv::Matx33d A = cv::Matx33d::eye();
  A(0, 0) = L(0, 0), A(0, 1) = L(0, 1), A(1, 0) = L(1, 0), A(1, 1) = L(1, 1);
  A(0, 2) = c.x - L(0, 0) * c.x - L(0, 1) * c.y + dx;
  A(1, 2) = c.y - L(1, 0) * c.x - L(1, 1) * c.y + dy;
  const cv::Matx33d T(to_tex(0, 0), 0, to_tex(0, 2), 0, to_tex(1, 1), to_tex(1, 2), 0, 0, 1);
  const cv::Matx33d Ma = T, Mb = T * A.inv();
  cv::warpAffine(tex, a32, cv::Mat(Ma).rowRange(0, 2), cv::Size(kW, kH), cv::INTER_CUBIC | cv::WARP_INVERSE_MAP, cv::BORDER_REFLECT_101);
  cv::warpAffine(tex, b32, cv::Mat(Mb).rowRange(0, 2), cv::Size(kW, kH), cv::INTER_CUBIC | cv::WARP_INVERSE_MAP, cv::BORDER_REFLECT_101);
  Pair p;
  a32.convertTo(p.a, CV_8U);
  b32.convertTo(p.b, CV_8U, gain, offset);
  p.A = cv::Matx23d(A(0, 0), A(0, 1), A(0, 2), A(1, 0), A(1, 1), A(1, 2));
  return p;
}

Pair MakePair(double angle, double dx, double dy, uint32_t seed) {
  const double ca = std::cos(angle), sa = std::sin(angle);
  return MakeWarpedPair(cv::Matx22d(ca, -sa, sa, ca), dx, dy, seed);
}

cv::Point2f Apply(const cv::Matx23d& A, const cv::Point2f& p) {
  return cv::Point2f(static_cast<float>(A(0, 0) * p.x + A(0, 1) * p.y + A(0, 2)), static_cast<float>(A(1, 0) * p.x + A(1, 1) * p.y + A(1, 2)));
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::vector<cv::Point2f> Corners(const cv::Mat& img) {
  std::vector<cv::Point2f> pts;
  cv::goodFeaturesToTrack(img, pts, 300, 0.01, 8);
  return pts;
}

struct Tracked {
  std::vector<cv::Point2f> pts;
  std::vector<uint8_t> st;
};

TEST(LucasKanade, TracksAKnownMotionAsWellAsOpenCv) {
  for (const auto& [angle, dx, dy, levels] :
       std::vector<std::tuple<double, double, double, int>>{{0.0, 0.37, -0.61, 0}, {0.02, 3.3, 1.7, 2}, {-0.05, -11.4, 6.2, 3}}) {
    SCOPED_TRACE("motion " + std::to_string(angle) + " rad, (" + std::to_string(dx) + ", " + std::to_string(dy) + ") px, levels " + std::to_string(levels));
    const Pair pair = MakePair(angle, dx, dy, 7);
    const std::vector<cv::Point2f> pts = Corners(pair.a);
    ASSERT_GT(pts.size(), 200u);
    LkOptions o;
    o.window = 11;
    o.max_level = levels;
    o.epsilon = 0.01;
    const LkPyramid pa = LkPyramid::FromImage(pair.a, levels, o.window), pb = LkPyramid::FromImage(pair.b, levels, o.window);
    Tracked ours, cv_;
    TrackLk(pa, pb, pts, &ours.pts, &ours.st, o);
    cv::calcOpticalFlowPyrLK(pair.a, pair.b, pts, cv_.pts, cv_.st, cv::noArray(), cv::Size(o.window, o.window), levels,
                             cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, o.max_iterations, o.epsilon));
    std::vector<double> err_ours, err_cv, diff;
    int both = 0, only_cv = 0, only_ours = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
      // Points whose window leaves the image in b are not the comparison's concern.
      const cv::Point2f t = Apply(pair.A, pts[i]);
      if (t.x < 8 || t.y < 8 || t.x > kW - 9 || t.y > kH - 9) continue;
      if (ours.st[i] && cv_.st[i]) {
        ++both;
        err_ours.push_back(cv::norm(ours.pts[i] - t));
        err_cv.push_back(cv::norm(cv_.pts[i] - t));
        diff.push_back(cv::norm(ours.pts[i] - cv_.pts[i]));
      } else {
        only_cv += cv_.st[i] && !ours.st[i];
        only_ours += ours.st[i] && !cv_.st[i];
      }
    }
    ASSERT_GT(both, 150);
    // Status: the same points succeed (OpenCV's fixed point and our float may differ at a
    // threshold, so a point or two).
    EXPECT_LE(only_cv, 2);
    EXPECT_LE(only_ours, 2);
    // Accuracy against the truth: the translation alone is near exact for both; with rotation
    // the window's translation-only model limits both alike. Ours within 10% + 0.005 px of
    // OpenCV's median and 90th percentile (ours is float, OpenCV 16-bit fixed point).
    const double med_ours = Median(err_ours), med_cv = Median(err_cv);
    std::sort(err_ours.begin(), err_ours.end());
    std::sort(err_cv.begin(), err_cv.end());
    const double p90_ours = err_ours[err_ours.size() * 9 / 10], p90_cv = err_cv[err_cv.size() * 9 / 10];
    EXPECT_LE(med_ours, 1.1 * med_cv + 0.005) << "ours " << med_ours << " px, OpenCV " << med_cv << " px";
    EXPECT_LE(p90_ours, 1.1 * p90_cv + 0.005) << "ours " << p90_ours << " px, OpenCV " << p90_cv << " px";
    EXPECT_LT(med_ours, 0.1);
    // Point by point: the two implementations of one algorithm agree to a few hundredths.
    EXPECT_LT(Median(diff), 0.02);
  }
}

TEST(LucasKanade, StartsFromTheGuessAndStopsAtEpsilon) {
  const Pair pair = MakePair(0.0, 14.6, -9.3, 11);
  const std::vector<cv::Point2f> pts = Corners(pair.a);
  LkOptions o;
  o.max_level = 0;  // 15 px off on one level fails without the guess and succeeds with it.
  const LkPyramid pa = LkPyramid::FromImage(pair.a, 0, o.window), pb = LkPyramid::FromImage(pair.b, 0, o.window);
  std::vector<cv::Point2f> next;
  std::vector<uint8_t> st;
  TrackLk(pa, pb, pts, &next, &st, o);
  int good_without = 0, good_with = 0, n = 0;
  for (size_t i = 0; i < pts.size(); ++i) good_without += st[i] && cv::norm(next[i] - Apply(pair.A, pts[i])) < 0.1;
  o.use_initial = true;
  for (size_t i = 0; i < pts.size(); ++i) next[i] = Apply(pair.A, pts[i]) + cv::Point2f(1.3f, -0.8f);
  TrackLk(pa, pb, pts, &next, &st, o);
  for (size_t i = 0; i < pts.size(); ++i) {
    const cv::Point2f t = Apply(pair.A, pts[i]);
    if (t.x < 8 || t.y < 8 || t.x > kW - 9 || t.y > kH - 9) continue;
    ++n;
    good_with += st[i] && cv::norm(next[i] - t) < 0.1;
  }
  EXPECT_LT(good_without, n / 10);
  EXPECT_GT(good_with, n * 9 / 10);
  // A coarse stop leaves more error than a fine one, and no more than a few times epsilon.
  std::vector<double> err_fine, err_coarse;
  for (double eps : {0.01, 0.3}) {
    o.epsilon = eps;
    for (size_t i = 0; i < pts.size(); ++i) next[i] = Apply(pair.A, pts[i]) + cv::Point2f(1.3f, -0.8f);
    TrackLk(pa, pb, pts, &next, &st, o);
    for (size_t i = 0; i < pts.size(); ++i) {
      if (st[i]) (eps < 0.1 ? err_fine : err_coarse).push_back(cv::norm(next[i] - Apply(pair.A, pts[i])));
    }
  }
  EXPECT_LT(Median(err_fine), Median(err_coarse));
  EXPECT_LT(Median(err_coarse), 0.3);
}

TEST(LucasKanade, FailsOffTheImageAndOnAFlatImage) {
  const Pair pair = MakePair(0.0, 2.0, 1.0, 3);
  LkOptions o;
  o.max_level = 2;
  const LkPyramid pa = LkPyramid::FromImage(pair.a, 2, o.window), pb = LkPyramid::FromImage(pair.b, 2, o.window);
  // Starting points whose windows lie wholly outside the image (OpenCV's rule: the window's
  // corner more than a window off), and one inside.
  const std::vector<cv::Point2f> pts{{-20.f, 100.f}, {100.f, kH + 16.f}, {kW + 10.f, 50.f}, {160.f, 120.f}};
  std::vector<cv::Point2f> ours, theirs;
  std::vector<uint8_t> st, st_cv;
  TrackLk(pa, pb, pts, &ours, &st, o);
  cv::calcOpticalFlowPyrLK(pair.a, pair.b, pts, theirs, st_cv, cv::noArray(), cv::Size(o.window, o.window), 2);
  for (size_t i = 0; i < pts.size(); ++i) EXPECT_EQ(st[i], st_cv[i]) << "point " << i;
  EXPECT_EQ(st[3], 1);
  // A flat image: every window's gradient matrix is singular.
  const cv::Mat flat(kH, kW, CV_8U, cv::Scalar(128));
  const LkPyramid pf = LkPyramid::FromImage(flat, 2, o.window);
  TrackLk(pf, pb, pts, &ours, &st, o);
  for (size_t i = 0; i < pts.size(); ++i) EXPECT_EQ(st[i], 0) << "point " << i;
}

TEST(LucasKanade, PortablePathMatchesTheDispatchedOne) {
  const Pair pair = MakePair(0.03, -4.2, 2.9, 5);
  const std::vector<cv::Point2f> pts = Corners(pair.a);
  LkOptions o;
  o.max_level = 3;
  for (int window : {7, 11, 15, 21}) {
    o.window = window;
    const LkPyramid pa = LkPyramid::FromImage(pair.a, 3, window), pb = LkPyramid::FromImage(pair.b, 3, window);
    std::vector<cv::Point2f> p1, p2;
    std::vector<uint8_t> s1, s2;
    TrackLk(pa, pb, pts, &p1, &s1, o);
    TrackLkPortable(pa, pb, pts, &p2, &s2, o);
    int differ = 0;
    double worst = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
      differ += s1[i] != s2[i];
      if (s1[i] && s2[i]) worst = std::max(worst, static_cast<double>(cv::norm(p1[i] - p2[i])));
    }
    // Fused multiply-adds round differently: the same stops, positions within 1e-3 px.
    EXPECT_LE(differ, 1) << "window " << window;
    EXPECT_LT(worst, 1e-3) << "window " << window;
  }
}

TEST(LucasKanade, PyramidLevelsAreOpenCvs) {
  const Pair pair = MakePair(0.0, 0.0, 0.0, 9);
  const LkPyramid p = LkPyramid::FromImage(pair.a, 3, 11);
  std::vector<cv::Mat> cv_pyr;
  const int cv_levels = cv::buildOpticalFlowPyramid(pair.a, cv_pyr, cv::Size(11, 11), 3, false);
  ASSERT_EQ(p.levels(), cv_levels + 1);
  for (int l = 0; l < p.levels(); ++l) {
    ASSERT_EQ(p.level(l).size(), cv_pyr[l].size());
    EXPECT_EQ(cv::norm(p.level(l), cv_pyr[l], cv::NORM_INF), 0) << "level " << l;
    // The border is reflected as OpenCV's (BORDER_REFLECT_101).
    cv::Mat ours, theirs;
    const cv::Mat& lv = p.level(l);
    cv::Mat whole(lv.rows + 2 * 11, lv.cols + 2 * 11, CV_8U);
    for (int y = -11; y < lv.rows + 11; ++y) {
      for (int x = -11; x < lv.cols + 11; ++x) whole.at<uint8_t>(y + 11, x + 11) = lv.data[y * static_cast<ptrdiff_t>(lv.step) + x];
    }
    cv::copyMakeBorder(cv_pyr[l], theirs, 11, 11, 11, 11, cv::BORDER_REFLECT_101);
    EXPECT_EQ(cv::norm(whole, theirs, cv::NORM_INF), 0) << "level " << l;
  }
}

// The keyframes' affine re-alignment on a patch scaled by 1.15, turned by 8 deg and sheared, with
// its brightness scaled by 0.8 and offset by 20 grey levels: started from the truth's position
// rounded to the pixel and an identity warp, it lands on the truth (165 points, median 0.009 px,
// against 0.353 px of a translation-only alignment started the same way) and recovers the linear
// map (entries within 0.011); a flat template and a window off the image fail.
TEST(AlignAffine, RecoversAScaledTurnedShearedPatch) {
  const double ang = 8 * M_PI / 180, ca = std::cos(ang), sa = std::sin(ang);
  const cv::Matx22d L = cv::Matx22d(ca, -sa, sa, ca) * cv::Matx22d(1.15, 0.06, 0, 1.15);
  const Pair pr = MakeWarpedPair(L, 3.3, -2.6, 11, 0.8, 20);
  const LkPyramid a = LkPyramid::FromImage(pr.a, 0, 8), b = LkPyramid::FromImage(pr.b, 0, 8);
  std::vector<double> err_affine, err_translation;
  double worst_map = 0;
  int failed = 0;
  for (const cv::Point2f& p : Corners(pr.a)) {
    const cv::Point2f truth = Apply(pr.A, p);
    if (truth.x < 20 || truth.y < 20 || truth.x > kW - 20 || truth.y > kH - 20 || p.x < 20 || p.y < 20 || p.x > kW - 20 || p.y > kH - 20) continue;
    cv::Point2f q(std::round(truth.x), std::round(truth.y));
    cv::Matx22f A = cv::Matx22f::eye();
    if (!AlignAffine(a, p, b, &q, &A, AffineOptions{})) {
      ++failed;
      continue;
    }
    err_affine.push_back(cv::norm(q - truth));
    for (int k = 0; k < 4; ++k) worst_map = std::max(worst_map, std::abs(A.val[k] - L.val[k]));
    std::vector<cv::Point2f> to{cv::Point2f(std::round(truth.x), std::round(truth.y))};
    std::vector<uint8_t> st;
    LkOptions o;
    o.window = 15, o.max_level = 0, o.use_initial = true;
    TrackLk(a, b, {p}, &to, &st, o);
    if (st[0]) err_translation.push_back(cv::norm(to[0] - truth));
  }
  ASSERT_GT(err_affine.size(), 100u);
  EXPECT_LT(failed, static_cast<int>(err_affine.size()) / 20);
  const double med = Median(err_affine), med_t = Median(err_translation);
  std::printf("affine: %zu points, median error %.3f px (translation only: %.3f px), worst linear-map entry error %.4f, %d failed\n", err_affine.size(), med,
              med_t, worst_map, failed);
  EXPECT_LT(med, 0.05);
  EXPECT_LT(med, 0.5 * med_t);
  EXPECT_LT(worst_map, 0.05);

  // The portable path (no AVX2 gathers) lands on the same points: the two differ only in rounding
  // (fused multiply-adds).
  int compared = 0;
  double worst_paths = 0;
  for (const cv::Point2f& p : Corners(pr.a)) {
    if (p.x < 20 || p.y < 20 || p.x > kW - 20 || p.y > kH - 20) continue;
    AffineTemplate t;
    if (!t.Build(a, p, AffineOptions{}.window)) continue;
    const cv::Point2f truth = Apply(pr.A, p);
    cv::Point2f q1(std::round(truth.x), std::round(truth.y)), q2 = q1;
    cv::Matx22f A1 = cv::Matx22f::eye(), A2 = A1;
    const bool ok1 = AlignAffine(t, b, &q1, &A1, AffineOptions{}), ok2 = AlignAffinePortable(t, b, &q2, &A2, AffineOptions{});
    EXPECT_EQ(ok1, ok2);
    if (!ok1 || !ok2) continue;
    ++compared;
    worst_paths = std::max(worst_paths, static_cast<double>(cv::norm(q1 - q2)));
  }
  std::printf("portable against AVX2: %d points, worst difference %.2e px\n", compared, worst_paths);
  EXPECT_GT(compared, 100);
  EXPECT_LT(worst_paths, 1e-3);  // px; the alignment itself stops at 0.01 px steps.

  // No texture: refused.
  const cv::Mat flat(kH, kW, CV_8UC1, cv::Scalar(128));
  const LkPyramid f = LkPyramid::FromImage(flat, 0, 8);
  cv::Point2f q(100, 100);
  cv::Matx22f A = cv::Matx22f::eye();
  EXPECT_FALSE(AlignAffine(f, cv::Point2f(100, 100), f, &q, &A, AffineOptions{}));
  // A window past the image's border.
  q = cv::Point2f(-30, 50);
  EXPECT_FALSE(AlignAffine(a, cv::Point2f(100, 100), b, &q, &A, AffineOptions{}));
}

}  // namespace
}  // namespace omni::vio::internal
