#include "omni/core/remap.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace omni {

Result<RemapTable> RemapTable::Create(int src_width, int src_height, int out_width, int out_height, const float* map_x, const float* map_y) {
  constexpr int kMax = std::numeric_limits<int16_t>::max();
  if (src_width < 2 || src_height < 2 || src_width > kMax || src_height > kMax)
    return InvalidArgumentError("RemapTable: source size " + std::to_string(src_width) + "x" + std::to_string(src_height) +
                                " is not within 2x2 .. 32767x32767");
  if (out_width < 1 || out_height < 1 || out_width > kMax || out_height > kMax)
    return InvalidArgumentError("RemapTable: output size " + std::to_string(out_width) + "x" + std::to_string(out_height) +
                                " is not within 1x1 .. 32767x32767");
  RemapTable t;
  t.src_width_ = src_width, t.src_height_ = src_height, t.out_width_ = out_width, t.out_height_ = out_height;
  const size_t n = static_cast<size_t>(out_width) * out_height;
  t.x_.assign(n, 0), t.y_.assign(n, 0), t.fx_.assign(n, 0), t.fy_.assign(n, 0);
  constexpr float kScale = 1 << kFractionBits;
  for (size_t i = 0; i < n; ++i) {
    const float x = map_x[i], y = map_y[i];
    // Off by more than a pixel (or not a number): no tap of the footprint inside.
    if (!(x > -1.f && y > -1.f && x < src_width && y < src_height)) {
      t.empty_.push_back(static_cast<uint32_t>(i));
      continue;
    }
    int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    int fx = static_cast<int>(std::lround((x - x0) * kScale)), fy = static_cast<int>(std::lround((y - y0) * kScale));
    if (fx == (1 << kFractionBits)) ++x0, fx = 0;
    if (fy == (1 << kFractionBits)) ++y0, fy = 0;
    const Tap tap{static_cast<int16_t>(x0), static_cast<int16_t>(y0), static_cast<uint8_t>(fx), static_cast<uint8_t>(fy)};
    if (x0 >= 0 && y0 >= 0 && x0 + 1 < src_width && y0 + 1 < src_height) {
      t.x_[i] = tap.x, t.y_[i] = tap.y, t.fx_[i] = tap.fx, t.fy_[i] = tap.fy;
    } else {
      t.edge_.push_back({static_cast<uint32_t>(i), tap});
    }
  }
  return t;
}

namespace {

constexpr int kOne = 1 << RemapTable::kFractionBits, kShift = 2 * RemapTable::kFractionBits, kHalf = 1 << (kShift - 1);

// The fixed-point bilinear value of taps a b (top row), c d (bottom row), weights in 1/128.
inline uint8_t Blend(int a, int b, int c, int d, int fx, int fy) {
  const int top = a * (kOne - fx) + b * fx, bottom = c * (kOne - fx) + d * fx;
  return static_cast<uint8_t>((top * (kOne - fy) + bottom * fy + kHalf) >> kShift);
}

uint16_t Load16(const uint8_t* p) {
  uint16_t v;
  std::memcpy(&v, p, 2);
  return v;
}

#if defined(__SSE2__)
// Lane k of the eight: pixel k's two taps of the top row into `top`, of the bottom row into `bottom`.
template <int k>
inline void Lane(const uint8_t* src, size_t src_step, const int16_t* xs, const int16_t* ys, __m128i* top, __m128i* bottom) {
  const uint8_t* s = src + ys[k] * src_step + xs[k];
  *top = _mm_insert_epi16(*top, Load16(s), k);
  *bottom = _mm_insert_epi16(*bottom, Load16(s + src_step), k);
}
#endif

}  // namespace

void RemapTable::Apply(const uint8_t* src, size_t src_step, uint8_t* dst, size_t dst_step) const {
  for (int v = 0; v < out_height_; ++v) {
    const size_t row = static_cast<size_t>(v) * out_width_;
    const int16_t* xs = x_.data() + row;
    const int16_t* ys = y_.data() + row;
    const uint8_t* fxs = fx_.data() + row;
    const uint8_t* fys = fy_.data() + row;
    uint8_t* out = dst + v * dst_step;
    int u = 0;
#if defined(__SSE2__)
    // Eight pixels at a time: each pixel's two taps of a row are one 16-bit load; the weighted sums
    // are the scalar loop's, exactly (16-bit products summed in pairs into 32 bits).
    const __m128i zero = _mm_setzero_si128(), one = _mm_set1_epi16(kOne), half = _mm_set1_epi32(kHalf);
    for (; u + 8 <= out_width_; u += 8) {
      __m128i top = zero, bottom = zero;
      Lane<0>(src, src_step, xs + u, ys + u, &top, &bottom);
      Lane<1>(src, src_step, xs + u, ys + u, &top, &bottom);
      Lane<2>(src, src_step, xs + u, ys + u, &top, &bottom);
      Lane<3>(src, src_step, xs + u, ys + u, &top, &bottom);
      Lane<4>(src, src_step, xs + u, ys + u, &top, &bottom);
      Lane<5>(src, src_step, xs + u, ys + u, &top, &bottom);
      Lane<6>(src, src_step, xs + u, ys + u, &top, &bottom);
      Lane<7>(src, src_step, xs + u, ys + u, &top, &bottom);
      const __m128i fx = _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(fxs + u)), zero);
      const __m128i fy = _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(fys + u)), zero);
      const __m128i gx = _mm_sub_epi16(one, fx), gy = _mm_sub_epi16(one, fy);
      // Rows: a * (1 - fx) + b * fx per pixel, as 32 bits, packed back to 16 (at most 255 * 128).
      const __m128i wx_lo = _mm_unpacklo_epi16(gx, fx), wx_hi = _mm_unpackhi_epi16(gx, fx);
      const __m128i t = _mm_packs_epi32(_mm_madd_epi16(_mm_unpacklo_epi8(top, zero), wx_lo), _mm_madd_epi16(_mm_unpackhi_epi8(top, zero), wx_hi));
      const __m128i b = _mm_packs_epi32(_mm_madd_epi16(_mm_unpacklo_epi8(bottom, zero), wx_lo), _mm_madd_epi16(_mm_unpackhi_epi8(bottom, zero), wx_hi));
      // Columns: top * (1 - fy) + bottom * fy, rounded.
      const __m128i lo = _mm_srai_epi32(_mm_add_epi32(_mm_madd_epi16(_mm_unpacklo_epi16(t, b), _mm_unpacklo_epi16(gy, fy)), half), kShift);
      const __m128i hi = _mm_srai_epi32(_mm_add_epi32(_mm_madd_epi16(_mm_unpackhi_epi16(t, b), _mm_unpackhi_epi16(gy, fy)), half), kShift);
      _mm_storel_epi64(reinterpret_cast<__m128i*>(out + u), _mm_packus_epi16(_mm_packs_epi32(lo, hi), zero));
    }
#endif
    for (; u < out_width_; ++u) {
      const uint8_t* s = src + ys[u] * src_step + xs[u];
      out[u] = Blend(s[0], s[1], s[src_step], s[src_step + 1], fxs[u], fys[u]);
    }
  }
  // Footprints partly off the image: the taps outside count as 0.
  const auto at = [&](int x, int y) -> int { return x >= 0 && y >= 0 && x < src_width_ && y < src_height_ ? src[y * src_step + x] : 0; };
  for (const auto& [i, t] : edge_) {
    dst[(i / out_width_) * dst_step + i % out_width_] = Blend(at(t.x, t.y), at(t.x + 1, t.y), at(t.x, t.y + 1), at(t.x + 1, t.y + 1), t.fx, t.fy);
  }
  for (uint32_t i : empty_) dst[(i / out_width_) * dst_step + i % out_width_] = 0;
}

Eigen::Vector2f RemapTable::Source(int u, int v) const {
  const uint32_t i = static_cast<uint32_t>(v) * out_width_ + u;
  if (std::binary_search(empty_.begin(), empty_.end(), i)) return Eigen::Vector2f::Constant(std::numeric_limits<float>::quiet_NaN());
  const auto edge = std::lower_bound(edge_.begin(), edge_.end(), i, [](const std::pair<uint32_t, Tap>& e, uint32_t x) { return e.first < x; });
  const Tap t = edge != edge_.end() && edge->first == i ? edge->second : Tap{x_[i], y_[i], fx_[i], fy_[i]};
  constexpr float kScale = 1 << kFractionBits;
  return Eigen::Vector2f(t.x + t.fx / kScale, t.y + t.fy / kScale);
}

}  // namespace omni
