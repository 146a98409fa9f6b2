#include "omni/formats/grey_image.h"

#include <opencv2/imgproc.hpp>

namespace omni::formats {

Result<cv::Mat> GreyImage(const CameraImage& image) {
  const uint32_t step = image.step ? image.step : static_cast<uint32_t>(image.width);
  auto need = [&](int channels) -> Status {
    if (image.width <= 0 || image.height <= 0 || step < static_cast<uint32_t>(image.width * channels) ||
        image.data.size() < static_cast<size_t>(step) * image.height) {
      return DataLossError("image " + std::to_string(image.width) + "x" + std::to_string(image.height) + " " + image.encoding + ": " +
                           std::to_string(image.data.size()) + " bytes is too short");
    }
    return Status::Ok();
  };
  auto* data = const_cast<uint8_t*>(image.data.data());
  if (image.encoding == "mono8" || image.encoding == "8UC1") {
    OMNI_RETURN_IF_ERROR(need(1));
    return cv::Mat(image.height, image.width, CV_8UC1, data, step);
  }
  if (image.encoding == "bgr8" || image.encoding == "rgb8") {
    OMNI_RETURN_IF_ERROR(need(3));
    cv::Mat grey;
    cv::cvtColor(cv::Mat(image.height, image.width, CV_8UC3, data, step), grey, image.encoding == "bgr8" ? cv::COLOR_BGR2GRAY : cv::COLOR_RGB2GRAY);
    return grey;
  }
  return InvalidArgumentError("image encoding '" + image.encoding + "' is not supported (mono8, bgr8, rgb8)");
}

}  // namespace omni::formats
