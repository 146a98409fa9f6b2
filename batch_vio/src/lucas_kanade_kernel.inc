// The tracking kernel of lucas_kanade.cc, included there twice: once for the portable code path
// and, on x86-64, once more under `#pragma GCC target("avx2,fma")` with OMNI_LK_AVX2 defined.
// Not a header: it defines functions in the namespace it is included into.

// Eight floats; on x86 without AVX the compiler splits them into two SSE registers, on arm64 into
// two NEON registers.
using V8 = float __attribute__((vector_size(32)));
using I8 = int32_t __attribute__((vector_size(32)));
using U8x8 = uint8_t __attribute__((vector_size(8)));
constexpr int kLanes = 8;
constexpr I8 kIota = {0, 1, 2, 3, 4, 5, 6, 7};

#ifndef OMNI_LK_INLINE
#define OMNI_LK_INLINE [[gnu::always_inline]] inline
#endif

OMNI_LK_INLINE V8 Load(const float* p) {
  V8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
OMNI_LK_INLINE void Store(float* p, V8 v) { std::memcpy(p, &v, sizeof v); }
// Eight bytes as floats. GCC 12 converts a byte vector element by element (__builtin_convertvector
// scalarises), so x86 widens explicitly.
OMNI_LK_INLINE V8 LoadBytes(const uint8_t* p) {
#if defined(OMNI_LK_AVX2)
  return _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
#elif defined(__SSE2__)
  const __m128i zero = _mm_setzero_si128();
  const __m128i w = _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)), zero);
  const __m128 lo = _mm_cvtepi32_ps(_mm_unpacklo_epi16(w, zero)), hi = _mm_cvtepi32_ps(_mm_unpackhi_epi16(w, zero));
  return V8{lo[0], lo[1], lo[2], lo[3], hi[0], hi[1], hi[2], hi[3]};
#else
  U8x8 u;
  std::memcpy(&u, p, sizeof u);
  return __builtin_convertvector(u, V8);
#endif
}
OMNI_LK_INLINE V8 Splat(float x) { return V8{} + x; }
OMNI_LK_INLINE V8 Mask(V8 v, I8 keep) { return reinterpret_cast<V8>(reinterpret_cast<I8>(v) & keep); }
OMNI_LK_INLINE float Sum(V8 v) {
  float s = 0;
  for (int i = 0; i < kLanes; ++i) s += v[i];
  return s;
}

// Scharr's x and y differences at lanes c.. of the middle of three rows (unnormalised).
OMNI_LK_INLINE void Scharr(const float* up, const float* mid, const float* down, int c, V8* gx, V8* gy) {
  *gx = 3.0f * (Load(up + c + 2) - Load(up + c)) + 10.0f * (Load(mid + c + 2) - Load(mid + c)) + 3.0f * (Load(down + c + 2) - Load(down + c));
  *gy = 3.0f * (Load(down + c) - Load(up + c)) + 10.0f * (Load(down + c + 1) - Load(up + c + 1)) + 3.0f * (Load(down + c + 2) - Load(up + c + 2));
}

// Bilinear weights of a sub-pixel offset (a, b), and their blend of the four taps at t, t + 1,
// t + stride, t + stride + 1.
struct Bilinear {
  V8 w00, w01, w10, w11;
  OMNI_LK_INLINE Bilinear(float a, float b) : w00(Splat((1 - a) * (1 - b))), w01(Splat(a * (1 - b))), w10(Splat((1 - a) * b)), w11(Splat(a * b)) {}
  OMNI_LK_INLINE V8 At(const float* t, int stride) const { return w00 * Load(t) + w01 * Load(t + 1) + w10 * Load(t + stride) + w11 * Load(t + stride + 1); }
};

// OpenCV's rejection of a window (its units: Scharr gradients, 32 per grey level per px; sums
// scaled by 2^-20, i.e. ours times 2^-10).
constexpr float kMinEigThreshold = 1e-4f;
constexpr float kOpenCvScale = 1.0f / 1024.0f;
constexpr float kScharrNorm = 1.0f / 32.0f;  // Scharr's [3 10 3] difference of a unit ramp.

// Largest window's buffers: the template's converted rows (win + 3 rows of up to 32 floats), the
// sampled patch, and the flat window arrays (win rows of win + 1 lanes, rounded up to 8 lanes,
// plus the reads one row and one lane past).
constexpr int kMaxT = 32;
constexpr int kMaxS = LkPyramid::kMaxWindow + 1;
constexpr int kFlat = ((LkPyramid::kMaxWindow * kMaxS + kLanes - 1) / kLanes) * kLanes + kMaxS + 2 * kLanes;

struct Scratch {
  alignas(32) float rows[(LkPyramid::kMaxWindow + 4) * kMaxT + kLanes];
  alignas(32) float patch[(LkPyramid::kMaxWindow + 3) * kMaxT + kLanes];
  alignas(32) float iv[kFlat], ix[kFlat], iy[kFlat], j[kFlat];
  alignas(32) float gx[(LkPyramid::kMaxWindow + 3) * kMaxT + kLanes], gy[(LkPyramid::kMaxWindow + 3) * kMaxT + kLanes];  // Border windows' per-pixel gradients.
};

// Rows of `count` bytes from (x, y) of `img` (its border readable), as floats `stride` apart;
// each row is written in whole vectors (ceil(count / 8) of them) that may run into the next row's
// place, which that row then overwrites.
template <int Chunks>
OMNI_LK_INLINE void ConvertRowsOf(const uint8_t* src, size_t step, int n_rows, int stride, float* out) {
  for (int r = 0; r < n_rows; ++r, src += step, out += stride) {
    for (int c = 0; c < Chunks; ++c) Store(out + c * kLanes, LoadBytes(src + c * kLanes));
  }
}
OMNI_LK_INLINE void ConvertRows(const cv::Mat& img, int x, int y, int n_rows, int count, int stride, float* out) {
  const uint8_t* src = img.data + static_cast<ptrdiff_t>(y) * static_cast<ptrdiff_t>(img.step) + x;
  // The chunk count as a constant (the inner loop unrolled): windows up to 15 px take 2, up to
  // kMaxWindow 3 or 4.
  switch ((count + kLanes - 1) / kLanes) {
    case 1:
      return ConvertRowsOf<1>(src, img.step, n_rows, stride, out);
    case 2:
      return ConvertRowsOf<2>(src, img.step, n_rows, stride, out);
    case 3:
      return ConvertRowsOf<3>(src, img.step, n_rows, stride, out);
    default:
      return ConvertRowsOf<4>(src, img.step, n_rows, stride, out);
  }
}

// A window whose footprint reaches past the image: OpenCV pads its derivative images with zeros
// (buildOpticalFlowPyramid's BORDER_CONSTANT), so the pixels outside carry no gradient, and the
// reflected border's mirrored motion does not pull the track. The window's gradients again, as
// the bilinear blend of per-pixel Scharr gradients (from the template's converted rows, T floats
// apart) that are zero outside the image; only windows at the edge come here.
OMNI_LK_INLINE void BorderGradients(const cv::Mat& I, int x0, int y0, float a, float b, int win, int T, Scratch& s) {
  const int S = win + 1;
  for (int j = 0; j <= win; ++j) {
    const int Y = y0 + j;
    const I8 row_in = I8{} + ((Y >= 0 && Y < I.rows) ? -1 : 0);
    const float* up = s.rows + j * T;
    const float* mid = up + T;
    const float* down = mid + T;
    for (int c = 0; c <= win; c += kLanes) {
      const I8 X = kIota + (x0 + c);
      const I8 keep = row_in & (X >= 0) & (X < I.cols);
      V8 gx, gy;
      Scharr(up, mid, down, c, &gx, &gy);
      Store(s.gx + j * T + c, Mask(gx * kScharrNorm, keep));
      Store(s.gy + j * T + c, Mask(gy * kScharrNorm, keep));
    }
  }
  const Bilinear w(a, b);
  for (int j = 0; j < win; ++j) {
    for (int c = 0; c < S; c += kLanes) {
      const I8 keep = (kIota + c) < win;
      Store(s.ix + j * S + c, Mask(w.At(s.gx + j * T + c, T), keep));
      Store(s.iy + j * S + c, Mask(w.At(s.gy + j * T + c, T), keep));
    }
  }
}

OMNI_LK_INLINE void TrackPoint(const LkPyramid& prev, const LkPyramid& next, cv::Point2f prev_pt, cv::Point2f* next_pt, uint8_t* status, const LkOptions& o,
                               int max_level, Scratch& s) {
  const int win = o.window;
  const float half = static_cast<float>((win - 1) / 2);
  const int S = win + 1;                                     // Lanes per window row (one of them padding).
  const int N = ((win * S + kLanes - 1) / kLanes) * kLanes;  // Lanes of the flat window.
  const int T = ((win + 3 + kLanes - 1) / kLanes) * kLanes;  // Floats per converted template row.
  const float eps2 = static_cast<float>(o.epsilon * o.epsilon);
  *status = 1;
  cv::Point2f guess = *next_pt;
  for (int level = max_level; level >= 0; --level) {
    const float scale = 1.0f / static_cast<float>(1 << level);
    const cv::Mat& I = prev.level(level);
    const cv::Mat& J = next.level(level);
    const cv::Point2f p = prev_pt * scale - cv::Point2f(half, half);
    cv::Point2f q = level == max_level ? (o.use_initial ? guess * scale : prev_pt * scale) : *next_pt * 2.0f;
    *next_pt = q;
    const int x0 = cvFloor(p.x), y0 = cvFloor(p.y);
    if (x0 < -win || x0 >= I.cols || y0 < -win || y0 >= I.rows) {
      if (level == 0) *status = 0;
      continue;
    }
    // The template: the (win + 2)^2 patch sampled at the point, its Scharr gradients inside.
    {
      const float a = p.x - x0, b = p.y - y0;
      const Bilinear w(a, b);
      ConvertRows(I, x0 - 1, y0 - 1, win + 3, win + 3, T, s.rows);
      for (int r = 0; r < win + 2; ++r) {
        for (int c = 0; c < T; c += kLanes) Store(s.patch + r * T + c, w.At(s.rows + r * T + c, T));
      }
      V8 a11{}, a12{}, a22{};
      for (int r = 0; r < win; ++r) {
        const float* up = s.patch + r * T;
        const float* mid = up + T;
        const float* down = mid + T;
        const int at = r * S;
        // Whole vectors across the row's S lanes; lanes from win on (the padding, and the next
        // row's first lanes, which that row overwrites) get zero gradient and value.
        for (int c = 0; c < S; c += kLanes) {
          const I8 keep = (kIota + c) < win;
          V8 gx, gy;
          Scharr(up, mid, down, c, &gx, &gy);
          Store(s.ix + at + c, Mask(gx * kScharrNorm, keep));
          Store(s.iy + at + c, Mask(gy * kScharrNorm, keep));
          Store(s.iv + at + c, Mask(Load(mid + c + 1), keep));
        }
      }
      if (x0 < 0 || y0 < 0 || x0 + win >= I.cols || y0 + win >= I.rows) BorderGradients(I, x0, y0, a, b, win, T, s);
      for (int k = win * S; k < N; ++k) s.ix[k] = s.iy[k] = s.iv[k] = 0.0f;
      for (int k = 0; k < N; k += kLanes) {
        const V8 gx = Load(s.ix + k), gy = Load(s.iy + k);
        a11 += gx * gx;
        a12 += gx * gy;
        a22 += gy * gy;
      }
      const float A11 = Sum(a11), A12 = Sum(a12), A22 = Sum(a22);
      const float c11 = A11 * kOpenCvScale, c12 = A12 * kOpenCvScale, c22 = A22 * kOpenCvScale;
      const float D = c11 * c22 - c12 * c12;
      const float min_eig = (c22 + c11 - std::sqrt((c11 - c22) * (c11 - c22) + 4.0f * c12 * c12)) / (2.0f * win * win);
      if (min_eig < kMinEigThreshold || D < FLT_EPSILON) {
        if (level == 0) *status = 0;
        continue;
      }
      const float inv_det = 1.0f / (A11 * A22 - A12 * A12);
      // The iterations.
      q -= cv::Point2f(half, half);
      cv::Point2f prev_delta;
      for (int it = 0; it < o.max_iterations; ++it) {
        const int x1 = cvFloor(q.x), y1 = cvFloor(q.y);
        if (x1 < -win || x1 >= J.cols || y1 < -win || y1 >= J.rows) {
          if (level == 0) *status = 0;
          break;
        }
        const float u = q.x - x1, v = q.y - y1;
        const Bilinear wj(u, v);
        ConvertRows(J, x1, y1, win + 1, S, S, s.j);
        V8 b1{}, b2{};
        for (int k = 0; k < N; k += kLanes) {
          const V8 d = wj.At(s.j + k, S) - Load(s.iv + k);
          b1 += d * Load(s.ix + k);
          b2 += d * Load(s.iy + k);
        }
        const float B1 = Sum(b1), B2 = Sum(b2);
        const cv::Point2f delta((A12 * B2 - A22 * B1) * inv_det, (A12 * B1 - A11 * B2) * inv_det);
        q += delta;
        *next_pt = q + cv::Point2f(half, half);
        if (delta.dot(delta) <= eps2) break;
        if (it > 0 && std::abs(delta.x + prev_delta.x) < 0.01f && std::abs(delta.y + prev_delta.y) < 0.01f) {
          *next_pt -= delta * 0.5f;
          break;
        }
        prev_delta = delta;
      }
    }
  }
}

void TrackAll(const LkPyramid& prev, const LkPyramid& next, const std::vector<cv::Point2f>& prev_pts, std::vector<cv::Point2f>* next_pts,
              std::vector<uint8_t>* status, const LkOptions& o) {
  const int max_level = std::max(0, std::min({o.max_level, prev.levels() - 1, next.levels() - 1}));
  if (!o.use_initial) *next_pts = prev_pts;
  next_pts->resize(prev_pts.size());
  status->assign(prev_pts.size(), 0);
  // Zeroed once per thread: every lane a window loop reads is a finite float from then on.
  thread_local Scratch s{};
  for (size_t i = 0; i < prev_pts.size(); ++i) TrackPoint(prev, next, prev_pts[i], &(*next_pts)[i], &(*status)[i], o, max_level, s);
}
