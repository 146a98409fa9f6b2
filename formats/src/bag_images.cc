// DecodeMono8Image (rosbag.h): the one part of the bag readers that decodes JPEG/PNG, in its own
// file so that only the commands that convert images (omni import) link OpenCV's image codecs.
#include <fmt/format.h>

#include <cstring>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "omni/formats/ros2_messages.h"
#include "omni/formats/rosbag.h"

namespace omni::formats {

namespace {
Result<CameraImage> DecodeMono8ImageOrThrow(const std::string& type, std::string_view data, int64_t* stamp_ns) {
  const std::string bare = BareType(type);
  cv::Mat m;
  std::string compressed;
  CameraImage raw;
  if (bare == "sensor_msgs/CompressedImage") {
    if (IsRos2Type(type)) {
      OMNI_ASSIGN_OR_RETURN(ros2::CompressedImage ci, ros2::Decode<ros2::CompressedImage>(data));
      *stamp_ns = ros2::TimeToNs(ci.header.stamp);
      compressed.assign(ci.data.begin(), ci.data.end());
    } else {
      OMNI_ASSIGN_OR_RETURN(ros1::CompressedImage ci, ros1::DecodeCompressedImage(data));
      *stamp_ns = ci.header.stamp_ns;
      compressed = std::move(ci.data);
    }
    if (compressed.empty() || compressed.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
      return DataLossError("compressed image without data");
    }
    const cv::Mat buf(1, static_cast<int>(compressed.size()), CV_8UC1, compressed.data());
    try {
      m = cv::imdecode(buf, cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception& e) {
      return DataLossError(std::string("compressed image data does not decode: ") + e.what());
    }
    if (m.empty()) return DataLossError("compressed image data does not decode (JPEG or PNG expected)");
  } else if (bare == "sensor_msgs/Image") {
    if (IsRos2Type(type)) {
      OMNI_ASSIGN_OR_RETURN(ros2::Image im, ros2::Decode<ros2::Image>(data));
      *stamp_ns = ros2::TimeToNs(im.header.stamp);
      raw.width = static_cast<int>(im.width);
      raw.height = static_cast<int>(im.height);
      raw.encoding = im.encoding;
      raw.step = im.step;
      raw.data = std::move(im.data);
    } else {
      OMNI_ASSIGN_OR_RETURN(ros1::Image im, ros1::DecodeImage(data));
      *stamp_ns = im.header.stamp_ns;
      raw = std::move(im.image);
    }
    auto* px = raw.data.data();
    const std::string& e = raw.encoding;
    const size_t need = (e == "mono8" || e == "8UC1") ? 1 : (e == "mono16" || e == "16UC1") ? 2 : (e == "bgr8" || e == "rgb8") ? 3 : 4;
    if (raw.width <= 0 || raw.height <= 0 || raw.step < need * static_cast<size_t>(raw.width) ||
        uint64_t{raw.step} * static_cast<uint64_t>(raw.height) > raw.data.size()) {
      return DataLossError(fmt::format("sensor_msgs/Image: {}x{} {} with a step of {}", raw.width, raw.height, e, raw.step));
    }
    if (e == "mono8" || e == "8UC1") {
      if (raw.step == static_cast<uint32_t>(raw.width)) {
        raw.encoding = "mono8";
        return raw;
      }
      m = cv::Mat(raw.height, raw.width, CV_8UC1, px, raw.step);
    } else if (e == "bgr8" || e == "rgb8") {
      cv::cvtColor(cv::Mat(raw.height, raw.width, CV_8UC3, px, raw.step), m, e == "bgr8" ? cv::COLOR_BGR2GRAY : cv::COLOR_RGB2GRAY);
    } else if (e == "bgra8" || e == "rgba8") {
      cv::cvtColor(cv::Mat(raw.height, raw.width, CV_8UC4, px, raw.step), m, e == "bgra8" ? cv::COLOR_BGRA2GRAY : cv::COLOR_RGBA2GRAY);
    } else if (e == "mono16" || e == "16UC1") {
      cv::Mat(raw.height, raw.width, CV_16UC1, px, raw.step).convertTo(m, CV_8UC1, 1.0 / 256.0);
    } else {
      return UnimplementedError("image encoding '" + e + "' (mono8, mono16, bgr8, rgb8, bgra8, rgba8)");
    }
  } else {
    return InvalidArgumentError("'" + type + "' is not an image type");
  }
  CameraImage out;
  out.width = m.cols;
  out.height = m.rows;
  out.encoding = "mono8";
  out.step = static_cast<uint32_t>(m.cols);
  out.data.resize(static_cast<size_t>(m.cols) * m.rows);
  for (int r = 0; r < m.rows; ++r) std::memcpy(out.data.data() + static_cast<size_t>(r) * m.cols, m.ptr(r), m.cols);
  return out;
}

}  // namespace

Result<CameraImage> DecodeMono8Image(const std::string& type, std::string_view data, int64_t* stamp_ns) {
  try {  // OpenCV reports bad pixels by exceptions; here they are errors like any other.
    return DecodeMono8ImageOrThrow(type, data, stamp_ns);
  } catch (const cv::Exception& e) {
    return DataLossError(std::string("image does not convert: ") + e.what());
  }
}

}  // namespace omni::formats
