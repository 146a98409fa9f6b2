#include "omni/calibration/detector.h"

#include "omni/calibration/intrinsics.h"

#include "homography.h"
#include "tag_reading.h"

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

using internal::Bilinear;
using internal::Quad;
using internal::SetCorners;
using internal::ToMarkerOrder;
using internal::Verify;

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

}  // namespace
namespace internal {

// The same inside the image, -1 where (x, y) is not between four pixels.
double Bilinear(const cv::Mat& gray, double x, double y) {
  if (!(x >= 0 && y >= 0 && x < gray.cols - 1 && y < gray.rows - 1)) return -1;
  return BilinearClamped(gray, x, y);
}

}  // namespace internal
namespace {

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

}  // namespace
namespace internal {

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

}  // namespace internal
namespace {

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

}  // namespace
namespace internal {

// The inverse: a quad in Kalibr's order to the screen order that starts at the marker's top-left.
Quad ToMarkerOrder(const Quad& kalibr) {
  Quad marker;
  for (int k = 0; k < 4; ++k) marker[kMarkerCorner[k]] = kalibr[k];
  return marker;
}

}  // namespace internal
namespace {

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

}  // namespace
namespace internal {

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

}  // namespace internal
namespace {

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

}  // namespace omni::calibration
