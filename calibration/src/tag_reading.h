#pragma once
// Reading AprilGrid tags in an image (internal): what the detector (detector.cc) and TartanCalib's
// refinements (undistorted_refinement.cc) share.

#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>

#include <Eigen/Core>

#include <array>
#include <utility>
#include <vector>

#include "omni/calibration/detector.h"

namespace omni::calibration::internal {

using Quad = std::array<cv::Point2f, 4>;

// The image at (x, y), bilinear; -1 where (x, y) is not between four pixels.
double Bilinear(const cv::Mat& gray, double x, double y);

// Whether the quad (screen-clockwise from the marker's top-left) reads as tag `id` with at most
// `max_bits` of its 36 bits differing.
bool Verify(const cv::Mat& gray, const Quad& q, const cv::aruco::Dictionary& dict, int border_bits, const DetectorOptions& o, int id, int max_bits);

// A quad in Kalibr's corner order to the screen order that starts at the marker's top-left.
Quad ToMarkerOrder(const Quad& kalibr);

// The observation's corners: these (point id, pixel) pairs, ids ascending.
void SetCorners(std::vector<std::pair<int, Eigen::Vector2d>> points, TargetObservation* obs);

}  // namespace omni::calibration::internal
