#include "omni/calibration/detector.h"

#include "omni/calibration/intrinsics.h"

#include "homography.h"

#include <fmt/format.h>
#include <Eigen/Cholesky>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>

namespace omni::calibration {
namespace {

using Quad = std::array<cv::Point2f, 4>;

// One decoded tag: its corners in Kalibr's order (bottom-left, bottom-right, top-right, top-left of
// the printed tag).
struct TagHit {
  Quad corners;
  bool from_completion = false;
};

double Cross(const cv::Point2f& a, const cv::Point2f& b, const cv::Point2f& c) { return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x); }

// Convex, non-degenerate and clockwise on screen (image y down), as a marker's top-left, top-right,
// bottom-right, bottom-left corners are when the printed tag is seen from the front (a mirror
// image turns the other way).
bool PlausibleQuad(const Quad& q, double min_side) {
  for (int k = 0; k < 4; ++k) {
    if (!(Cross(q[k], q[(k + 1) % 4], q[(k + 2) % 4]) > 0)) return false;
    const cv::Point2f d = q[(k + 1) % 4] - q[k];
    if (std::sqrt(d.dot(d)) < min_side) return false;
  }
  return true;
}

// Candidate quadrilaterals (clockwise on screen) from one adaptive threshold of the image, its
// black regions shrunk by 1 .. max_shrink pixels in turn (one contour search per shrink); each
// returned grown back by its shrink, in the pixels of an image `scale` times larger.
void FindCandidates(const cv::Mat& gray, int max_shrink, double min_side, float scale, std::vector<Quad>* out) {
  cv::Mat bin;
  const int block = std::max(3, (std::min(gray.cols, gray.rows) / 40) | 1);
  cv::adaptiveThreshold(gray, bin, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, block, 7);
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Point> poly;
  for (int shrink = max_shrink > 0 ? 1 : 0; shrink <= max_shrink; ++shrink) {
    if (shrink > 0) cv::erode(bin, bin, kernel);  // Cumulative: `shrink` pixels in all.
    contours.clear();
    cv::findContours(bin, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);  // Leaves `bin` as it is (OpenCV >= 3.2).
    for (const auto& c : contours) {
      if (c.size() < 4 * min_side) continue;
      cv::approxPolyDP(c, poly, 0.04 * cv::arcLength(c, true), true);
      if (poly.size() != 4 || !cv::isContourConvex(poly)) continue;
      Quad q;
      cv::Point2f centre(0, 0);
      for (int k = 0; k < 4; ++k) centre += cv::Point2f(poly[k]) * 0.25f;
      for (int k = 0; k < 4; ++k) {
        cv::Point2f v = cv::Point2f(poly[k]) - centre;
        const float n = std::sqrt(v.dot(v));
        q[k] = cv::Point2f(poly[k]) + v * ((shrink + 0.5f) * 1.41421356f / std::max(n, 1e-3f));
      }
      // Contours come either way round: make it clockwise on screen.
      if (Cross(q[0], q[1], q[2]) < 0) std::swap(q[1], q[3]);
      // Pixel centres: pixel i of the smaller image covers pixels scale * i .. scale * (i + 1) - 1.
      for (cv::Point2f& p : q) p = p * scale + cv::Point2f(0.5f, 0.5f) * (scale - 1);
      out->push_back(q);
    }
    if (max_shrink == 0) break;
  }
}

double Side(const Quad& q) {
  double s = 0;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2f d = q[(k + 1) % 4] - q[k];
    s += std::sqrt(d.dot(d));
  }
  return s / 4;
}

void RefineCorners(const cv::Mat& gray, Quad* q) {
  // The corners are X-junctions of the tag's 2-cell border and the gap squares (3 cells for
  // Kalibr's 0.3 spacing): a window of 1.2 cells either side sees only that junction. (Towards a
  // fisheye's edge, where tags are squeezed radially, a window sized on the short side converges
  // to the wrong junction more often than this one is biased: up to ~1 px there.)
  const int win = std::clamp(static_cast<int>(std::lround(1.2 * Side(*q) / 10.0)), 2, 16);
  std::vector<cv::Point2f> pts(q->begin(), q->end());
  for (const cv::Point2f& p : pts) {
    if (p.x < win + 1 || p.y < win + 1 || p.x > gray.cols - win - 2 || p.y > gray.rows - win - 2) return;
  }
  cv::cornerSubPix(gray, pts, {win, win}, {-1, -1}, cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 0.005));
  std::copy(pts.begin(), pts.end(), q->begin());
}

// The image at (x, y), bilinear, its border replicated (images of 2 x 2 pixels or more).
double BilinearClamped(const cv::Mat& gray, double x, double y) {
  x = std::clamp(x, 0.0, gray.cols - 1.0);
  y = std::clamp(y, 0.0, gray.rows - 1.0);
  const int x0 = std::min(static_cast<int>(x), gray.cols - 2), y0 = std::min(static_cast<int>(y), gray.rows - 2);
  const double fx = x - x0, fy = y - y0;
  const uint8_t* r0 = gray.ptr<uint8_t>(y0) + x0;
  const uint8_t* r1 = gray.ptr<uint8_t>(y0 + 1) + x0;
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

// The same inside the image, -1 where (x, y) is not between four pixels.
double Bilinear(const cv::Mat& gray, double x, double y) {
  if (!(x >= 0 && y >= 0 && x < gray.cols - 1 && y < gray.rows - 1)) return -1;
  return BilinearClamped(gray, x, y);
}

// Reads the data bits of the quad (corners clockwise on screen, starting anywhere): 6 x 6 cells of
// 0/1 (white = 1) inside a black border that must read black. False where the quad has too little
// contrast or its border is not black.
bool ReadBits(const cv::Mat& gray, const Quad& q, int border_bits, const DetectorOptions& o, cv::Mat* bits) {
  const int cells = 6 + 2 * border_bits, px = 5;
  const float size = static_cast<float>(cells * px);
  const cv::Point2f dst[4] = {{0, 0}, {size, 0}, {size, size}, {0, size}};
  const cv::Point2f src[4] = {q[0], q[1], q[2], q[3]};
  // Each cell's value: the mean of the image (bilinear, its border replicated) at the central
  // (px - 2)^2 pixels of the cell in a px-pixel-per-cell fronto-parallel view of the quad.
  if (gray.cols < 2 || gray.rows < 2) return false;
  const cv::Matx33d H(cv::getPerspectiveTransform(dst, src));
  auto sample = [&](double x, double y) {
    const cv::Vec3d p = H * cv::Vec3d(x, y, 1);
    return BilinearClamped(gray, p[0] / p[2], p[1] / p[2]);
  };
  auto is_border = [&](int r, int c) { return r < border_bits || c < border_bits || r >= cells - border_bits || c >= cells - border_bits; };
  std::vector<double> border, inner;
  cv::Mat values(cells, cells, CV_64F);
  for (int r = 0; r < cells; ++r) {
    for (int c = 0; c < cells; ++c) {
      double v = 0;
      for (int i = 1; i < px - 1; ++i) {
        for (int j = 1; j < px - 1; ++j) v += sample(c * px + j, r * px + i);
      }
      v /= (px - 2) * (px - 2);
      values.at<double>(r, c) = v;
      (is_border(r, c) ? border : inner).push_back(v);
    }
  }
  std::nth_element(border.begin(), border.begin() + border.size() / 2, border.end());
  const double black = border[border.size() / 2];
  std::sort(inner.begin(), inner.end());
  const double white = inner[inner.size() * 9 / 10];
  if (white - black < o.min_contrast) return false;
  const double threshold = 0.5 * (black + white);
  int border_white = 0;
  bits->create(6, 6, CV_8UC1);
  for (int r = 0; r < cells; ++r) {
    for (int c = 0; c < cells; ++c) {
      const bool w = values.at<double>(r, c) > threshold;
      if (is_border(r, c)) {
        border_white += w;
      } else {
        bits->at<uint8_t>(r - border_bits, c - border_bits) = w ? 1 : 0;
      }
    }
  }
  return border_white <= o.max_border_errors * static_cast<double>(border.size());
}

// Decodes a candidate against the whole family. On success *id is the tag and *rotation the
// number of quarter turns (OpenCV's convention: the marker's top-left is corners[(4 - rotation) % 4]).
bool Decode(const cv::Mat& gray, const Quad& q, const cv::aruco::Dictionary& dict, int border_bits, const DetectorOptions& o, int* id, int* rotation) {
  cv::Mat bits;
  return ReadBits(gray, q, border_bits, o, &bits) && dict.identify(bits, *id, *rotation, o.max_correction_rate);
}

// Verifies that a quad (screen order from the marker's top-left) shows tag `id` upright: at most
// `max_bits` of its 36 bits differ. Where geometry already says which tag must be there, this
// accepts tags too blurred or small for a search through the whole family; a wrong pattern
// agrees this well by chance with probability < 2e-5 (6 bits).
bool Verify(const cv::Mat& gray, const Quad& q, const cv::aruco::Dictionary& dict, int border_bits, const DetectorOptions& o, int id, int max_bits) {
  cv::Mat bits;
  if (!ReadBits(gray, q, border_bits, o, &bits)) return false;
  const cv::Mat expected = cv::aruco::Dictionary::getBitsFromByteList(dict.bytesList.rowRange(id, id + 1), 6);
  return cv::countNonZero(bits != expected) <= max_bits;
}

// The quad of a decoded candidate in Kalibr's corner order. The candidate runs clockwise on screen
// from some corner; the marker's own top-left is q[(4 - rotation) % 4]. On Kalibr's printed grids
// OpenCV's 36h11 marker image stands upside down (found on the reference platform's real frame:
// tag id + 1 lies towards the marker's left, id + tagCols towards its bottom), see kMarkerCorner.
Quad ToKalibrOrder(const Quad& q, int rotation) {
  Quad marker;  // Top-left, top-right, bottom-right, bottom-left of the marker image.
  for (int k = 0; k < 4; ++k) marker[k] = q[(k + 4 - rotation) % 4];
  Quad kalibr;
  for (int k = 0; k < 4; ++k) kalibr[k] = marker[kMarkerCorner[k]];
  return kalibr;
}

// The inverse: a quad in Kalibr's order to the screen order that starts at the marker's top-left.
Quad ToMarkerOrder(const Quad& kalibr) {
  Quad marker;
  for (int k = 0; k < 4; ++k) marker[kMarkerCorner[k]] = kalibr[k];
  return marker;
}

// Fits the homography target-plane -> image over the given tags' corners.
bool FitTagHomography(const CalibrationTarget& t, const std::map<int, TagHit>& hits, const std::vector<int>& tags, Eigen::Matrix3d* H) {
  std::vector<Eigen::Vector2d> plane, image;
  for (int tag : tags) {
    const std::array<int, 4> ids = t.TagCorners(tag);
    const TagHit& h = hits.at(tag);
    for (int k = 0; k < 4; ++k) {
      plane.push_back(t.Point(ids[k]).head<2>());
      image.emplace_back(h.corners[k].x, h.corners[k].y);
    }
  }
  return internal::FitHomography(plane, image, H);
}

Quad Predict(const CalibrationTarget& t, const Eigen::Matrix3d& H, int tag) {
  const std::array<int, 4> ids = t.TagCorners(tag);
  Quad q;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d p = internal::ApplyHomography(H, t.Point(ids[k]).head<2>());
    q[k] = cv::Point2f(static_cast<float>(p.x()), static_cast<float>(p.y()));
  }
  return q;
}

// Predicts a missing tag's corners from the tags around it: a homography (the perspective) plus a
// quadratic in the target plane fitted to what the homography leaves (a fisheye's curvature, which
// a homography extrapolates by up to a cell one tag away). The quadratic is ridge-regularised
// so that support along one row only still gives a stable (then nearly linear) correction.
bool PredictTag(const CalibrationTarget& t, const std::map<int, TagHit>& hits, const std::vector<int>& support, int tag, Quad* out) {
  Eigen::Matrix3d H;
  if (!FitTagHomography(t, hits, support, &H)) return false;
  *out = Predict(t, H, tag);
  if (support.size() < 2) return true;
  const double pitch = t.tag_size_m * (1 + t.tag_spacing);
  const Eigen::Vector3d centre = t.Point(t.TagCorners(tag)[0]);
  auto basis = [&](const Eigen::Vector3d& p) {
    const double x = (p.x() - centre.x()) / pitch, y = (p.y() - centre.y()) / pitch;
    Eigen::Matrix<double, 6, 1> b;
    b << 1, x, y, x * x, x * y, y * y;
    return b;
  };
  Eigen::Matrix<double, 6, 6> AtA = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 2> Atb = Eigen::Matrix<double, 6, 2>::Zero();
  for (int s : support) {
    const Quad pred = Predict(t, H, s);
    const std::array<int, 4> ids = t.TagCorners(s);
    for (int k = 0; k < 4; ++k) {
      const Eigen::Matrix<double, 6, 1> b = basis(t.Point(ids[k]));
      const cv::Point2f r = hits.at(s).corners[k] - pred[k];
      AtA += b * b.transpose();
      Atb.col(0) += b * r.x;
      Atb.col(1) += b * r.y;
    }
  }
  AtA.diagonal().array() += 0.1;  // Ridge (in units of one tag pitch).
  const Eigen::Matrix<double, 6, 2> coef = AtA.ldlt().solve(Atb);
  const std::array<int, 4> ids = t.TagCorners(tag);
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d d = coef.transpose() * basis(t.Point(ids[k]));
    (*out)[k] += cv::Point2f(static_cast<float>(d.x()), static_cast<float>(d.y()));
  }
  return true;
}

// The detected tags within `radius` tag steps of `tag` (excluding it).
std::vector<int> Neighbours(const CalibrationTarget& t, const std::map<int, TagHit>& hits, int tag, int radius) {
  std::vector<int> out;
  const int r0 = tag / t.tag_cols, c0 = tag % t.tag_cols;
  for (int r = r0 - radius; r <= r0 + radius; ++r) {
    for (int c = c0 - radius; c <= c0 + radius; ++c) {
      if (r < 0 || c < 0 || r >= t.tag_rows || c >= t.tag_cols || (r == r0 && c == c0)) continue;
      if (hits.count(r * t.tag_cols + c)) out.push_back(r * t.tag_cols + c);
    }
  }
  return out;
}

// The observation's corners: these (point id, pixel) pairs, ids ascending.
void SetCorners(std::vector<std::pair<int, Eigen::Vector2d>> points, TargetObservation* obs) {
  std::sort(points.begin(), points.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  obs->ids.clear();
  obs->corners.clear();
  for (const auto& [id, uv] : points) {
    obs->ids.push_back(id);
    obs->corners.push_back(uv);
  }
}

double MaxCornerDistance(const Quad& a, const Quad& b) {
  double m = 0;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2f d = a[k] - b[k];
    m = std::max(m, static_cast<double>(std::sqrt(d.dot(d))));
  }
  return m;
}

Result<TargetObservation> DetectCheckerboard(const CalibrationTarget& t, const cv::Mat& gray) {
  std::vector<cv::Point2f> corners;
  TargetObservation obs;
  if (!cv::findChessboardCornersSB(gray, {t.cols, t.rows}, corners, cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY)) return obs;
  for (int i = 0; i < static_cast<int>(corners.size()); ++i) {
    obs.ids.push_back(i);
    obs.corners.emplace_back(corners[i].x, corners[i].y);
  }
  return obs;
}

struct JunctionSample {
  double x, y, v;
};

// A blurred ideal X-junction: I(p) = m + a * erf(n1.(p - c) / s) * erf(n2.(p - c) / s), the two
// edges through c with unit normals n_k = (cos t_k, sin t_k). Fitted by Levenberg-Marquardt
// (analytic derivatives) to the samples within the window, starting at *c with the edges' normal
// angles t1, t2; *c is moved only when the fit converges to a junction (contrast, blur and edge
// angles plausible) within a third of the window. The centre of a point-symmetric junction is
// that of any point-symmetric blur, so the fit is unbiased where the model's single blur is not
// the image's; on noisy views it uses every pixel of the clean neighbourhood, where a gradient
// refinement's window has to stay small.
bool FitXJunction(const std::vector<JunctionSample>& samples, double t1, double t2, double window, Eigen::Vector2d* c) {
  if (samples.size() < 20) return false;
  using Vec7 = Eigen::Matrix<double, 7, 1>;
  using Mat7 = Eigen::Matrix<double, 7, 7>;
  // x = (cx, cy, t1, t2, log s, a, m).
  Vec7 x;
  x << c->x(), c->y(), t1, t2, 0.0, 0.0, 0.0;
  const double k2_sqrt_pi = 2.0 / std::sqrt(M_PI);
  auto evaluate = [&](const Vec7& p, Mat7* H, Vec7* g) {
    const double s = std::exp(p[4]);
    const Eigen::Vector2d n1(std::cos(p[2]), std::sin(p[2])), n2(std::cos(p[3]), std::sin(p[3]));
    const Eigen::Vector2d dn1(-n1.y(), n1.x()), dn2(-n2.y(), n2.x());
    double cost = 0;
    if (H) H->setZero(), g->setZero();
    for (const JunctionSample& q : samples) {
      const Eigen::Vector2d d(q.x - p[0], q.y - p[1]);
      const double u1 = n1.dot(d) / s, u2 = n2.dot(d) / s;
      const double e1 = std::erf(u1), e2 = std::erf(u2);
      const double r = p[6] + p[5] * e1 * e2 - q.v;
      cost += r * r;
      if (!H) continue;
      const double g1 = k2_sqrt_pi * std::exp(-u1 * u1), g2 = k2_sqrt_pi * std::exp(-u2 * u2);
      Vec7 J;
      const Eigen::Vector2d dc = -p[5] / s * (g1 * e2 * n1 + e1 * g2 * n2);
      J << dc.x(), dc.y(), p[5] * g1 * e2 * dn1.dot(d) / s, p[5] * e1 * g2 * dn2.dot(d) / s, -p[5] * (g1 * e2 * u1 + e1 * g2 * u2), e1 * e2, 1.0;
      H->selfadjointView<Eigen::Lower>().rankUpdate(J);
      *g += J * r;
    }
    return cost;
  };
  // Contrast and mean first (linear in them for the starting geometry).
  {
    Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
    Eigen::Vector2d b = Eigen::Vector2d::Zero();
    const Eigen::Vector2d n1(std::cos(t1), std::sin(t1)), n2(std::cos(t2), std::sin(t2));
    for (const JunctionSample& q : samples) {
      const Eigen::Vector2d d(q.x - x[0], q.y - x[1]);
      const Eigen::Vector2d row(std::erf(n1.dot(d)) * std::erf(n2.dot(d)), 1.0);
      A += row * row.transpose();
      b += row * q.v;
    }
    const Eigen::Vector2d am = A.ldlt().solve(b);
    x[5] = am[0];
    x[6] = am[1];
  }
  Mat7 H;
  Vec7 g;
  double cost = evaluate(x, &H, &g), lambda = 1e-3;
  bool converged = false;
  for (int it = 0; it < 30 && !converged; ++it) {
    Mat7 Hl = H.selfadjointView<Eigen::Lower>();
    Hl.diagonal() *= 1 + lambda;
    const Vec7 step = -Hl.ldlt().solve(g);
    if (!step.allFinite()) return false;
    const Vec7 trial = x + step;
    const double trial_cost = evaluate(trial, nullptr, nullptr);
    if (trial_cost < cost) {
      x = trial;
      cost = evaluate(x, &H, &g);
      lambda = std::max(1e-7, lambda / 10);
      converged = step.head<2>().norm() < 1e-4;
    } else {
      lambda *= 10;
      if (lambda > 1e6) break;
    }
  }
  const double s = std::exp(x[4]), angle = std::abs(std::remainder(x[2] - x[3], M_PI));
  const Eigen::Vector2d moved = x.head<2>() - *c;
  if (!converged || moved.norm() > window / 3 || !(s > 0.1 && s < window) || angle < 0.35 || std::abs(x[5]) < 10) return false;
  *c = x.head<2>();
  return true;
}

}  // namespace

Status DetectorOptions::Validate() const {
  if (max_shrink_px < 0 || max_shrink_px > 8) return InvalidArgumentError(fmt::format("max_shrink_px {} must be 0..8", max_shrink_px));
  if (half_resolution_passes < 0 || half_resolution_passes > 4)
    return InvalidArgumentError(fmt::format("half_resolution_passes {} must be 0..4", half_resolution_passes));
  if (!(max_correction_rate >= 0 && max_correction_rate <= 1)) return InvalidArgumentError("max_correction_rate must be in [0, 1]");
  if (!(max_border_errors >= 0 && max_border_errors < 0.5)) return InvalidArgumentError("max_border_errors must be in [0, 0.5)");
  if (min_tags < 1) return InvalidArgumentError("min_tags must be >= 1");
  return Status::Ok();
}

namespace {

using Dictionary = cv::Ptr<cv::aruco::Dictionary>;

// Every decoded candidate per id (the shrink passes find most tags more than once); a later
// candidate centred inside an already decoded quad is the same tag.
std::map<int, std::vector<Quad>> DecodeCandidates(const CalibrationTarget& t, const cv::Mat& gray, const DetectorOptions& o, const Dictionary& dict,
                                                  double min_side) {
  std::vector<Quad> candidates;
  FindCandidates(gray, o.max_shrink_px, min_side, 1, &candidates);
  if (o.half_resolution_passes > 0) {
    cv::Mat half;
    cv::pyrDown(gray, half);
    FindCandidates(half, o.half_resolution_passes, min_side / 2, 2, &candidates);
  }
  std::map<int, std::vector<Quad>> decoded;
  std::vector<Quad> found;
  for (Quad q : candidates) {
    const cv::Point2f centre = (q[0] + q[1] + q[2] + q[3]) * 0.25f;
    bool seen = false;
    for (const Quad& f : found) {
      seen = seen || cv::pointPolygonTest(std::vector<cv::Point2f>(f.begin(), f.end()), centre, false) > 0;
      if (seen) break;
    }
    if (seen) continue;
    RefineCorners(gray, &q);
    if (!PlausibleQuad(q, min_side)) continue;
    int id = -1, rotation = 0;
    if (!Decode(gray, q, *dict, t.tag_border_bits, o, &id, &rotation) || id >= t.NumTags()) continue;
    decoded[id].push_back(ToKalibrOrder(q, rotation));
    found.push_back(q);
  }
  return decoded;
}

// The ids whose places agree (within a pixel); an ambiguous id keeps the place its unambiguous
// neighbours predict, if one fits.
std::map<int, TagHit> ResolveDecoded(const CalibrationTarget& t, const std::map<int, std::vector<Quad>>& decoded, const DetectorOptions& o) {
  std::map<int, TagHit> hits;
  std::vector<int> ambiguous;
  for (const auto& [id, quads] : decoded) {
    bool agree = true;
    for (const Quad& q : quads) agree = agree && MaxCornerDistance(q, quads[0]) <= 1.0;
    if (agree) {
      hits.emplace(id, TagHit{quads[0], false});
    } else {
      ambiguous.push_back(id);
    }
  }
  for (int id : ambiguous) {
    const std::vector<int> near = Neighbours(t, hits, id, 2);
    Quad predicted;
    if (near.size() < 2 || !PredictTag(t, hits, near, id, &predicted)) continue;
    for (const Quad& q : decoded.at(id)) {
      if (MaxCornerDistance(q, predicted) <= o.max_neighbour_error * Side(q)) {
        hits.emplace(id, TagHit{q, false});
        break;
      }
    }
  }
  return hits;
}

// Grid completion: tags next to detected ones, where their neighbours' homography puts them. A
// tag that failed is tried again only once its support has grown (the same support predicts the
// same place: the same failure).
void CompleteGrid(const CalibrationTarget& t, const cv::Mat& gray, const DetectorOptions& o, const Dictionary& dict, double min_side,
                  std::map<int, TagHit>* hits) {
  std::map<int, std::vector<int>> failed_support;
  for (int round = 0; round < std::max(t.tag_rows, t.tag_cols) && !hits->empty(); ++round) {
    int added = 0;
    for (int tag = 0; tag < t.NumTags(); ++tag) {
      if (hits->count(tag)) continue;
      // The closest support predicts best under a fisheye's curvature: the 4-connected neighbours
      // where there are any, else the diagonal ones.
      std::vector<int> near;
      for (int n : Neighbours(t, *hits, tag, 1)) {
        if (n / t.tag_cols == tag / t.tag_cols || n % t.tag_cols == tag % t.tag_cols) near.push_back(n);
      }
      if (near.empty()) near = Neighbours(t, *hits, tag, 1);
      if (near.empty()) continue;
      // With a quadratic correction, the wider neighbourhood (two steps) helps.
      const std::vector<int> wide = Neighbours(t, *hits, tag, 2);
      const std::vector<int>& support = wide.size() >= 3 ? wide : near;
      auto failed = failed_support.find(tag);
      if (failed != failed_support.end() && failed->second == support) continue;
      failed_support[tag] = support;
      Quad q;
      if (!PredictTag(t, *hits, support, tag, &q)) continue;
      bool inside = true;
      for (const cv::Point2f& p : q) inside = inside && p.x >= 0 && p.y >= 0 && p.x <= gray.cols - 1 && p.y <= gray.rows - 1;
      if (!inside) continue;
      // Decode on the screen-clockwise order starting at the marker's top-left.
      Quad screen = ToMarkerOrder(q);
      RefineCorners(gray, &screen);
      if (!PlausibleQuad(screen, min_side) || !Verify(gray, screen, *dict, t.tag_border_bits, o, tag, 6)) continue;
      hits->emplace(tag, TagHit{ToKalibrOrder(screen, 0), true});
      ++added;
    }
    if (added == 0) break;
  }
}

// Geometry: each tag against the homography of its neighbours (two tag steps around); the ones
// off it are dropped.
void DropOffGridTags(const CalibrationTarget& t, const DetectorOptions& o, std::map<int, TagHit>* hits) {
  std::vector<int> outliers;
  for (const auto& [tag, hit] : *hits) {
    const std::vector<int> near = Neighbours(t, *hits, tag, 2);
    Quad predicted;
    if (near.size() < 2 || !PredictTag(t, *hits, near, tag, &predicted)) continue;
    if (MaxCornerDistance(predicted, hit.corners) > o.max_neighbour_error * Side(hit.corners)) outliers.push_back(tag);
  }
  for (int tag : outliers) hits->erase(tag);
}

}  // namespace

Result<TargetObservation> DetectTarget(const CalibrationTarget& t, const cv::Mat& gray, const DetectorOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_RETURN_IF_ERROR(t.Validate());
  if (gray.empty() || gray.type() != CV_8UC1) return InvalidArgumentError("target detection needs a non-empty mono8 image");
  if (t.type == TargetType::kCheckerboard) return DetectCheckerboard(t, gray);
  static const Dictionary dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_APRILTAG_36h11);
  const double min_side = 1.2 * (6 + 2 * t.tag_border_bits);  // 1.2 px per cell at least.
  std::map<int, TagHit> hits = ResolveDecoded(t, DecodeCandidates(t, gray, o, dict, min_side), o);
  if (o.complete_grid) CompleteGrid(t, gray, o, dict, min_side, &hits);
  DropOffGridTags(t, o, &hits);

  TargetObservation obs;
  if (static_cast<int>(hits.size()) < o.min_tags) return obs;
  std::vector<std::pair<int, Eigen::Vector2d>> points;
  for (const auto& [tag, hit] : hits) {
    const std::array<int, 4> ids = t.TagCorners(tag);
    for (int k = 0; k < 4; ++k) points.emplace_back(ids[k], Eigen::Vector2d(hit.corners[k].x, hit.corners[k].y));
    obs.tags_from_completion += hit.from_completion;
  }
  SetCorners(std::move(points), &obs);
  obs.tags = static_cast<int>(hits.size());
  return obs;
}

namespace {

// One corner of a tag (`quad`: the tag's four corners in Kalibr's order, pixels) refined in a
// virtual pinhole view along its ray (RefineCornersUndistorted). False where the view leaves the
// model's domain or the refinement fails.
bool RefineCornerUndistorted(const CalibrationTarget& t, const cv::Mat& gray, const CameraModel& model, const std::array<Eigen::Vector2d, 4>& quad, int k,
                             bool fit_junction, Eigen::Vector2d* out) {
  const Eigen::Vector2d c = quad[k];
  Eigen::Vector3d ray;
  if (!model.Unproject(c, &ray)) return false;
  // The virtual pinhole: z along the ray, the fisheye's larger local scale (pixels per radian).
  const Eigen::Vector3d x_axis = ray.unitOrthogonal(), y_axis = ray.cross(x_axis);
  Eigen::Matrix3d R_cam_virtual;
  R_cam_virtual << x_axis, y_axis, ray;
  double f = 0;
  for (const Eigen::Vector3d& axis : {x_axis, y_axis}) {
    Eigen::Vector2d uv;
    if (model.Project(Eigen::AngleAxisd(1e-3, axis) * ray, &uv)) f = std::max(f, (uv - c).norm() / 1e-3);
  }
  if (!(f > 0)) return false;
  // The tag's side in the virtual view sets the window: 0.8 cells either side (tried 0.8 - 1.5 on
  // rendered views: wider windows reach the tag's data bits where perspective shortens a side).
  double side = 0;
  for (int m = 0; m < 4; ++m) {
    Eigen::Vector3d a, b;
    if (!model.Unproject(quad[m], &a) || !model.Unproject(quad[(m + 1) % 4], &b)) continue;
    side += 0.25 * f * std::acos(std::clamp(a.dot(b), -1.0, 1.0));
  }
  const int win = std::clamp(static_cast<int>(std::lround(0.8 * side / 10.0)), 2, 16);
  // The junction fit's window: the corner's neighbours along the tag's two sides, in the view,
  // give the edges' directions and the cells' size there; within 1.7 cells of the corner the
  // pattern is the junction only (the tag's 2-cell black border, the 3-cell gap square, white).
  const int cells = 6 + 2 * t.tag_border_bits;
  std::array<Eigen::Vector2d, 2> along;
  bool have_edges = fit_junction;
  for (int m = 0; m < 2 && have_edges; ++m) {
    Eigen::Vector3d a;
    have_edges = model.Unproject(quad[(k + (m == 0 ? 1 : 3)) % 4], &a);
    const Eigen::Vector3d v = R_cam_virtual.transpose() * a;
    have_edges = have_edges && v.z() > 1e-3;
    if (have_edges) along[m] = f * v.head<2>() / v.z();
  }
  double fit_radius = 0;
  if (have_edges) fit_radius = std::clamp(1.7 * std::min(along[0].norm(), along[1].norm()) / cells, 2.5, 16.0);
  const int half = std::max(win + 4, static_cast<int>(std::ceil(fit_radius)) + 2), size = 2 * half + 1;
  cv::Mat mapx(size, size, CV_32FC1), mapy(size, size, CV_32FC1);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const Eigen::Vector3d rv((x - half) / f, (y - half) / f, 1.0);
      Eigen::Vector2d uv;
      if (!model.Project(R_cam_virtual * rv, &uv)) return false;
      mapx.at<float>(y, x) = static_cast<float>(uv.x());
      mapy.at<float>(y, x) = static_cast<float>(uv.y());
    }
  }
  cv::Mat patch;
  cv::remap(gray, patch, mapx, mapy, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  std::vector<cv::Point2f> p = {cv::Point2f(static_cast<float>(half), static_cast<float>(half))};
  cv::cornerSubPix(patch, p, {win, win}, {-1, -1}, cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 0.001));
  if (have_edges) {
    // Samples of the fisheye image (bilinear, not rounded to grey levels) on the view's pixels.
    std::vector<JunctionSample> samples;
    const double r2 = fit_radius * fit_radius;
    for (int y = 0; y < size; ++y) {
      for (int x = 0; x < size; ++x) {
        const double dx = x - p[0].x, dy = y - p[0].y;
        if (dx * dx + dy * dy > r2) continue;
        const double v = Bilinear(gray, mapx.at<float>(y, x), mapy.at<float>(y, x));
        if (v >= 0) samples.push_back({static_cast<double>(x), static_cast<double>(y), v});
      }
    }
    Eigen::Vector2d fitted(p[0].x, p[0].y);
    auto normal_angle = [](const Eigen::Vector2d& d) { return std::atan2(d.x(), -d.y()); };
    if (FitXJunction(samples, normal_angle(along[0]), normal_angle(along[1]), fit_radius, &fitted)) {
      p[0] = cv::Point2f(static_cast<float>(fitted.x()), static_cast<float>(fitted.y()));
    }
  }
  const Eigen::Vector3d rv((p[0].x - half) / f, (p[0].y - half) / f, 1.0);
  return model.Project(R_cam_virtual * rv, out);
}

// The tag's four corners (Kalibr's order) in the observation, by their indices there.
bool TagInObservation(const CalibrationTarget& t, const std::map<int, size_t>& index, int tag, std::array<size_t, 4>* at) {
  const std::array<int, 4> ids = t.TagCorners(tag);
  for (int k = 0; k < 4; ++k) {
    auto it = index.find(ids[k]);
    if (it == index.end()) return false;
    (*at)[k] = it->second;
  }
  return true;
}

}  // namespace

TargetObservation RefineCornersUndistorted(const CalibrationTarget& t, const cv::Mat& gray, const TargetObservation& obs, const CameraModel& model,
                                           double max_move_px, bool fit_junction) {
  TargetObservation out = obs;
  if (t.type != TargetType::kAprilGrid || gray.empty()) return out;
  std::map<int, size_t> index;
  for (size_t i = 0; i < obs.ids.size(); ++i) index[obs.ids[i]] = i;
  std::vector<bool> drop(obs.ids.size(), false);
  for (int tag = 0; tag < t.NumTags(); ++tag) {
    std::array<size_t, 4> at;
    if (!TagInObservation(t, index, tag, &at)) continue;
    std::array<Eigen::Vector2d, 4> quad;
    for (int k = 0; k < 4; ++k) quad[k] = obs.corners[at[k]];
    for (int k = 0; k < 4; ++k) {
      Eigen::Vector2d uv;
      if (!RefineCornerUndistorted(t, gray, model, quad, k, fit_junction, &uv)) continue;
      if ((uv - quad[k]).norm() <= max_move_px) {
        out.corners[at[k]] = uv;
      } else {
        drop[at[k]] = true;
      }
    }
  }
  if (std::find(drop.begin(), drop.end(), true) == drop.end()) return out;
  return out.Filtered([&](size_t i) { return !drop[i]; });
}

TargetObservation DetectTagsThroughModel(const CalibrationTarget& t, const cv::Mat& gray, const TargetObservation& obs, const CameraModel& model,
                                         const DetectorOptions& o, int* added) {
  if (added) *added = 0;
  if (t.type != TargetType::kAprilGrid || gray.empty() || obs.tags < 3) return obs;
  double rms = 0;
  Result<SE3> pose = EstimateTargetPose(t, obs, model, &rms);
  if (!pose.ok() || rms > 1.0) return obs;
  std::map<int, size_t> index;
  for (size_t i = 0; i < obs.ids.size(); ++i) index[obs.ids[i]] = i;
  const cv::Ptr<cv::aruco::Dictionary> dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_APRILTAG_36h11);
  const int cells = 6 + 2 * t.tag_border_bits;
  std::vector<std::pair<int, Eigen::Vector2d>> found;
  int new_tags = 0;
  for (int tag = 0; tag < t.NumTags(); ++tag) {
    std::array<size_t, 4> at;
    if (TagInObservation(t, index, tag, &at)) continue;
    const std::array<int, 4> ids = t.TagCorners(tag);
    std::array<Eigen::Vector2d, 4> predicted;
    bool in = true;
    for (int k = 0; k < 4 && in; ++k) {
      const Eigen::Vector3d p = *pose * t.Point(ids[k]);
      in = p.z() > 0 && model.Project(p, &predicted[k]) && model.InImage(predicted[k], 4);
    }
    if (!in) continue;
    // Tags a cell of which spans under 1.5 pixels are not read.
    double cell = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 4; ++k) cell = std::min(cell, (predicted[(k + 1) % 4] - predicted[k]).norm() / cells);
    if (cell < 1.5) continue;
    std::array<Eigen::Vector2d, 4> refined;
    for (int k = 0; k < 4 && in; ++k)
      in = RefineCornerUndistorted(t, gray, model, predicted, k, true, &refined[k]) && (refined[k] - predicted[k]).norm() < 0.5 * cell;
    if (!in) continue;
    Quad kalibr;
    for (int k = 0; k < 4; ++k) kalibr[k] = cv::Point2f(static_cast<float>(refined[k].x()), static_cast<float>(refined[k].y()));
    if (!Verify(gray, ToMarkerOrder(kalibr), *dict, t.tag_border_bits, o, tag, 4)) continue;
    for (int k = 0; k < 4; ++k) found.emplace_back(ids[k], refined[k]);
    ++new_tags;
  }
  if (added) *added = new_tags;
  if (new_tags == 0) return obs;
  TargetObservation out = obs;
  for (size_t i = 0; i < obs.ids.size(); ++i) found.emplace_back(obs.ids[i], obs.corners[i]);
  SetCorners(std::move(found), &out);
  out.tags += new_tags;
  return out;
}

}  // namespace omni::calibration
