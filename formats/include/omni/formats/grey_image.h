#pragma once
// A frame-set image as OpenCV's grey Mat, for the modules that run OpenCV kernels on the log's
// images (depth, calibration). Including this needs OpenCV's include path, which those modules have.
#include <opencv2/core.hpp>

#include "omni/core/status.h"
#include "omni/formats/log.h"

namespace omni::formats {

// A CV_8UC1 Mat of `image`: sharing its data for mono8, converted for bgr8 / rgb8. Errors name the
// encoding or the size that does not fit.
Result<cv::Mat> GreyImage(const CameraImage& image);

}  // namespace omni::formats
