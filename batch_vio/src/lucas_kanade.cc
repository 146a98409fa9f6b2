#include "lucas_kanade.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>

#include <opencv2/imgproc.hpp>

#if defined(__x86_64__) || defined(__SSE2__)
#include <immintrin.h>
#endif

namespace omni::vio::internal {

LkPyramid::LkPyramid(int width, int height) {
  padded_.emplace_back(height + 2 * kBorder, width + 2 * kBorder, CV_8UC1);
  levels_.push_back(padded_[0](cv::Rect(kBorder, kBorder, width, height)));
}

void LkPyramid::Build(int max_level, int min_size) {
  padded_.resize(1);
  levels_.resize(1);
  cv::Size size = levels_[0].size();
  for (int level = 0;; ++level) {
    if (level > 0) {
      padded_.emplace_back(size.height + 2 * kBorder, size.width + 2 * kBorder, CV_8UC1);
      levels_.push_back(padded_.back()(cv::Rect(kBorder, kBorder, size.width, size.height)));
      cv::pyrDown(levels_[level - 1], levels_[level], size);
    }
    // The level is a view into its padded buffer: only the border is written.
    cv::copyMakeBorder(levels_[level], padded_[level], kBorder, kBorder, kBorder, kBorder, cv::BORDER_REFLECT_101 | cv::BORDER_ISOLATED);
    size = cv::Size((size.width + 1) / 2, (size.height + 1) / 2);
    if (level >= max_level || size.width <= min_size || size.height <= min_size) break;
  }
}

LkPyramid LkPyramid::FromImage(const cv::Mat& gray, int max_level, int min_size) {
  LkPyramid p(gray.cols, gray.rows);
  gray.copyTo(p.base());
  p.Build(max_level, min_size);
  return p;
}

namespace {

namespace portable {
#include "lucas_kanade_kernel.inc"
}  // namespace portable

#if defined(__x86_64__)
#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace avx2 {
#define OMNI_LK_AVX2 1
#include "lucas_kanade_kernel.inc"
#undef OMNI_LK_AVX2
}  // namespace avx2
#pragma GCC pop_options
#endif

void CheckOptions(const LkOptions& o) {
  // Internal callers only: the front end validates its options; a wrong window here is a bug.
  CV_Assert(o.window >= 3 && o.window <= LkPyramid::kMaxWindow);
}

}  // namespace

void TrackLkPortable(const LkPyramid& prev, const LkPyramid& next, const std::vector<cv::Point2f>& prev_pts, std::vector<cv::Point2f>* next_pts,
                     std::vector<uint8_t>* status, const LkOptions& o) {
  CheckOptions(o);
  portable::TrackAll(prev, next, prev_pts, next_pts, status, o);
}

void TrackLk(const LkPyramid& prev, const LkPyramid& next, const std::vector<cv::Point2f>& prev_pts, std::vector<cv::Point2f>* next_pts,
             std::vector<uint8_t>* status, const LkOptions& o) {
  CheckOptions(o);
#if defined(__x86_64__)
  static const bool has_avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (has_avx2) return avx2::TrackAll(prev, next, prev_pts, next_pts, status, o);
#endif
  portable::TrackAll(prev, next, prev_pts, next_pts, status, o);
}

}  // namespace omni::vio::internal

namespace omni::vio::internal {
namespace {

// A padded level's pixels addressed from its buffer's corner: coordinates shifted by the border are
// positive inside it, so a conversion to integer floors them.
struct PaddedLevel {
  const uint8_t* origin;  // Pixel (-kBorder, -kBorder).
  size_t step;
  int cols, rows;
  explicit PaddedLevel(const cv::Mat& m)
      : origin(m.ptr<uint8_t>(0) - LkPyramid::kBorder * m.step[0] - LkPyramid::kBorder), step(m.step[0]), cols(m.cols), rows(m.rows) {}
  // Bilinear sample at (x, y) of the level (border-shifted by the caller: xs = x + kBorder).
  float Sample(float xs, float ys) const {
    const int ix = static_cast<int>(xs), iy = static_cast<int>(ys);
    const float ax = xs - static_cast<float>(ix), ay = ys - static_cast<float>(iy);
    const uint8_t* r0 = origin + static_cast<size_t>(iy) * step + ix;
    const uint8_t* r1 = r0 + step;
    const float top = r0[0] + ax * (static_cast<float>(r0[1]) - r0[0]), bottom = r1[0] + ax * (static_cast<float>(r1[1]) - r1[0]);
    return top + ay * (bottom - top);
  }
  // Whether a window of half-width h (plus a 1 px ring) warped by (c, A) stays inside the border.
  bool WindowInside(const cv::Point2d& c, const cv::Matx22d& A, int h) const {
    const double reach = h + 1.0;
    const double ex = (std::abs(A(0, 0)) + std::abs(A(0, 1))) * reach, ey = (std::abs(A(1, 0)) + std::abs(A(1, 1))) * reach;
    const double lo = -LkPyramid::kBorder + 2.0;
    return c.x - ex >= lo && c.y - ey >= lo && c.x + ex <= cols - lo - 2 && c.y + ey <= rows - lo - 2;
  }
};

// n bilinear samples along a row of the warped window: at (xs + u dx, ys + u dy), u = 0..n-1
// (border-shifted coordinates, inside the border).
void SampleRowPortable(const PaddedLevel& img, float xs, float ys, float dx, float dy, int n, float* out) {
  for (int u = 0; u < n; ++u) out[u] = img.Sample(xs + static_cast<float>(u) * dx, ys + static_cast<float>(u) * dy);
}

#if defined(__x86_64__)
// Eight samples at a time: the four neighbours of each by two 32-bit gathers (a pixel and the one
// right of it in the low bytes, from this row and the next).
__attribute__((target("avx2,fma"))) void SampleRowAvx2(const PaddedLevel& img, float xs, float ys, float dx, float dy, int n, float* out) {
  const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i step = _mm256_set1_epi32(static_cast<int>(img.step)), low = _mm256_set1_epi32(0xFF);
  const int* base = reinterpret_cast<const int*>(img.origin);
  if (n < 8) return SampleRowPortable(img, xs, ys, dx, dy, n, out);
  for (int u0 = 0; u0 < n; u0 += 8) {
    const int u = std::min(u0, n - 8);  // The last eight overlap the ones before (same values).
    const __m256 uu = _mm256_add_ps(lane, _mm256_set1_ps(static_cast<float>(u)));
    const __m256 x = _mm256_fmadd_ps(uu, _mm256_set1_ps(dx), _mm256_set1_ps(xs)), y = _mm256_fmadd_ps(uu, _mm256_set1_ps(dy), _mm256_set1_ps(ys));
    const __m256i ix = _mm256_cvttps_epi32(x), iy = _mm256_cvttps_epi32(y);
    const __m256 ax = _mm256_sub_ps(x, _mm256_cvtepi32_ps(ix)), ay = _mm256_sub_ps(y, _mm256_cvtepi32_ps(iy));
    const __m256i off = _mm256_add_epi32(_mm256_mullo_epi32(iy, step), ix);
    const __m256i top = _mm256_i32gather_epi32(base, off, 1), bot = _mm256_i32gather_epi32(base, _mm256_add_epi32(off, step), 1);
    const __m256 p00 = _mm256_cvtepi32_ps(_mm256_and_si256(top, low)), p01 = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(top, 8), low));
    const __m256 p10 = _mm256_cvtepi32_ps(_mm256_and_si256(bot, low)), p11 = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(bot, 8), low));
    const __m256 t = _mm256_fmadd_ps(ax, _mm256_sub_ps(p01, p00), p00), b = _mm256_fmadd_ps(ax, _mm256_sub_ps(p11, p10), p10);
    _mm256_storeu_ps(out + u, _mm256_fmadd_ps(ay, _mm256_sub_ps(b, t), t));
  }
}
#endif

bool HaveAvx2() {
#if defined(__x86_64__)
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return avx2;
#else
  return false;
#endif
}

void SampleRow(const PaddedLevel& img, float xs, float ys, float dx, float dy, int n, float* out, bool simd = true) {
#if defined(__x86_64__)
  if (simd && HaveAvx2()) return SampleRowAvx2(img, xs, ys, dx, dy, n, out);
#endif
  SampleRowPortable(img, xs, ys, dx, dy, n, out);
}

// Sums over a window's arrays, padded with zeros to a multiple of 8: eight independent partial
// sums, which the compiler keeps in vector lanes (a single running sum is one long dependency
// chain that strict floating point may not reorder).
constexpr int kLanes = 8;
int Padded(int n) { return (n + kLanes - 1) / kLanes * kLanes; }
float Dot(const float* a, const float* b, int n) {
  float acc[kLanes] = {};
  for (int i = 0; i < n; i += kLanes)
    for (int l = 0; l < kLanes; ++l) acc[l] += a[i + l] * b[i + l];
  float s = 0;
  for (float x : acc) s += x;
  return s;
}
float Sum(const float* a, int n) {
  float acc[kLanes] = {};
  for (int i = 0; i < n; i += kLanes)
    for (int l = 0; l < kLanes; ++l) acc[l] += a[i + l];
  float s = 0;
  for (float x : acc) s += x;
  return s;
}

}  // namespace

bool AffineTemplate::Build(const LkPyramid& ref, cv::Point2f ref_pt, int window) {
  data_.clear();
  t_dev_ = 0;
  const PaddedLevel T_img(ref.level(0));
  h_ = window / 2, n_ = 2 * h_ + 1, np_ = n_ * n_, npp_ = Padded(np_);
  constexpr int kMaxG = LkPyramid::kMaxWindow + 2;
  if (n_ > LkPyramid::kMaxWindow) return false;
  const cv::Point2d r(ref_pt.x, ref_pt.y);
  if (!T_img.WindowInside(r, cv::Matx22d::eye(), h_)) return false;
  const float B = static_cast<float>(LkPyramid::kBorder);
  // The template on an (n+2)^2 grid (a 1 px ring for central-difference gradients); every sample
  // has the same sub-pixel weights.
  const int g = n_ + 2;
  float Tg[kMaxG * kMaxG];
  for (int v = 0; v < g; ++v) SampleRow(T_img, static_cast<float>(r.x) + B - (h_ + 1), static_cast<float>(r.y) + B + (v - h_ - 1), 1.0f, 0.0f, g, Tg + v * g);
  // The template (zero mean) and its steepest-descent images d T / d p, one array per parameter
  // of W(x; p) = ((1 + p0) x + p2 y + p4, p1 x + (1 + p3) y + p5), at p = 0; the padding past
  // np_ is zero in every array, so it adds nothing to the sums.
  data_.assign(static_cast<size_t>(7) * npp_, 0.0f);
  float* T = data_.data();
  for (int v = 0; v < n_; ++v) {
    for (int u = 0; u < n_; ++u) {
      const int i = v * n_ + u, gi = (v + 1) * g + (u + 1);
      T[i] = Tg[gi];
      const float tx = 0.5f * (Tg[gi + 1] - Tg[gi - 1]), ty = 0.5f * (Tg[gi + g] - Tg[gi - g]);
      const float x = static_cast<float>(u - h_), y = static_cast<float>(v - h_);
      const float d[6] = {tx * x, ty * x, tx * y, ty * y, tx, ty};
      for (int k = 0; k < 6; ++k) sd(k)[i] = d[k];
    }
  }
  const float t_mean = Sum(T, npp_) / static_cast<float>(np_);
  for (int i = 0; i < np_; ++i) T[i] -= t_mean;
  const double t_var = Dot(T, T, npp_);
  if (!(t_var > np_ * 1.0)) return false;  // Under 1 grey level of deviation: no texture to align.
  cv::Matx<double, 6, 6> H;
  for (int a = 0; a < 6; ++a)
    for (int b = a; b < 6; ++b) H(a, b) = H(b, a) = Dot(sd(a), sd(b), npp_);
  // The translation block's smaller eigenvalue per pixel (grey levels^2 per px^2): too little
  // gradient makes the warp unobservable.
  const double ha = H(4, 4), hb = H(4, 5), hc = H(5, 5);
  if ((ha + hc - std::sqrt((ha - hc) * (ha - hc) + 4 * hb * hb)) / (2.0 * np_) < 1.0) return false;
  if (cv::invert(H, H_inv_, cv::DECOMP_CHOLESKY) == 0) return false;
  t_dev_ = std::sqrt(t_var / np_);
  return true;
}

bool AlignAffine(const LkPyramid& ref, cv::Point2f ref_pt, const LkPyramid& cur, cv::Point2f* pt, cv::Matx22f* A_io, const AffineOptions& o) {
  AffineTemplate t;
  return t.Build(ref, ref_pt, o.window) && AlignAffine(t, cur, pt, A_io, o);
}

bool AlignAffine(const AffineTemplate& tmpl, const LkPyramid& cur, cv::Point2f* pt, cv::Matx22f* A_io, const AffineOptions& o) {
  return detail::AlignAffineImpl(tmpl, cur, pt, A_io, o, true);
}

bool AlignAffinePortable(const AffineTemplate& tmpl, const LkPyramid& cur, cv::Point2f* pt, cv::Matx22f* A_io, const AffineOptions& o) {
  return detail::AlignAffineImpl(tmpl, cur, pt, A_io, o, false);
}

namespace detail {

bool AlignAffineImpl(const AffineTemplate& tmpl, const LkPyramid& cur, cv::Point2f* pt, cv::Matx22f* A_io, const AffineOptions& o, bool simd) {
  if (!tmpl.ok()) return false;
  const PaddedLevel I_img(cur.level(0));
  const int h = tmpl.h_, n = tmpl.n_, np = tmpl.np_, npp = tmpl.npp_;
  const float* T = tmpl.data_.data();
  const float B = static_cast<float>(LkPyramid::kBorder);
  constexpr int kMaxP = (LkPyramid::kMaxWindow * LkPyramid::kMaxWindow + kLanes - 1) / kLanes * kLanes;
  float I[kMaxP];
  for (int i = np; i < npp; ++i) I[i] = 0;
  cv::Matx22d A(A_io->val[0], A_io->val[1], A_io->val[2], A_io->val[3]);
  cv::Point2d p(pt->x, pt->y);
  bool converged = false;
  for (int it = 0; it < o.max_iterations; ++it) {
    if (!I_img.WindowInside(p, A, h)) return false;
    // The current image under the warp, row by row (x steps by A's first column).
    const float a00 = static_cast<float>(A(0, 0)), a01 = static_cast<float>(A(0, 1)), a10 = static_cast<float>(A(1, 0)), a11 = static_cast<float>(A(1, 1));
    for (int v = 0; v < n; ++v) {
      const float y = static_cast<float>(v - h), x0 = static_cast<float>(-h);
      SampleRow(I_img, static_cast<float>(p.x) + B + a00 * x0 + a01 * y, static_cast<float>(p.y) + B + a10 * x0 + a11 * y, a00, a10, n, I + v * n, simd);
    }
    const float i_mean = Sum(I, npp) / static_cast<float>(np);
    for (int i = 0; i < np; ++i) I[i] -= i_mean;
    const float i_var = Dot(I, I, npp);
    if (!(i_var > np * 1.0f)) return false;
    const float scale = static_cast<float>(tmpl.t_dev_ / std::sqrt(i_var / np));
    for (int i = 0; i < np; ++i) I[i] = I[i] * scale - T[i];  // The error.
    cv::Vec<double, 6> rhs;
    for (int k = 0; k < 6; ++k) rhs[k] = Dot(tmpl.sd(k), I, npp);
    const cv::Vec<double, 6> dp = tmpl.H_inv_ * rhs;
    // W <- W o W(dp)^-1, with W(dp) = (I + D, t): A' = A (I + D)^-1, p' = p - A' t.
    const cv::Matx22d M(1 + dp[0], dp[2], dp[1], 1 + dp[3]);
    const double det = M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0);
    if (!(std::abs(det) > 1e-6)) return false;
    A = A * (cv::Matx22d(M(1, 1), -M(0, 1), -M(1, 0), M(0, 0)) * (1.0 / det));
    const cv::Vec2d shift = A * cv::Vec2d(dp[4], dp[5]);
    p.x -= shift[0], p.y -= shift[1];
    if (std::hypot(shift[0], shift[1]) < o.epsilon) {
      converged = true;
      break;
    }
  }
  if (!converged) return false;
  // A's singular values: the patch neither shrank nor grew by more than 2x, nor folded.
  const cv::Matx22d AtA = A.t() * A;
  const double tr = AtA(0, 0) + AtA(1, 1), disc = std::sqrt(std::max(0.0, (AtA(0, 0) - AtA(1, 1)) * (AtA(0, 0) - AtA(1, 1)) + 4 * AtA(0, 1) * AtA(0, 1)));
  const double s_max = std::sqrt(0.5 * (tr + disc)), s_min = std::sqrt(std::max(0.0, 0.5 * (tr - disc)));
  const double detA = A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0);
  if (!(detA > 0 && s_max <= 2.0 && s_min >= 0.5)) return false;
  *pt = cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y));
  *A_io = cv::Matx22f(static_cast<float>(A(0, 0)), static_cast<float>(A(0, 1)), static_cast<float>(A(1, 0)), static_cast<float>(A(1, 1)));
  return true;
}

}  // namespace detail

}  // namespace omni::vio::internal
