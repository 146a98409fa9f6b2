#include "omni/depth/disparity.h"

#include <cmath>
#include <fstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

namespace omni::depth {
namespace {

Result<int> SgbmMode(const std::string& m) {
  if (m == "sgbm") return static_cast<int>(cv::StereoSGBM::MODE_SGBM);
  if (m == "hh") return static_cast<int>(cv::StereoSGBM::MODE_HH);
  if (m == "sgbm_3way") return static_cast<int>(cv::StereoSGBM::MODE_SGBM_3WAY);
  if (m == "hh4") return static_cast<int>(cv::StereoSGBM::MODE_HH4);
  return InvalidArgumentError("sgbm.mode: unknown mode '" + m + "' (expected sgbm, hh, sgbm_3way or hh4)");
}

class SgbmBackend : public DisparityBackend {
 public:
  explicit SgbmBackend(cv::Ptr<cv::StereoSGBM> sgbm) : sgbm_(std::move(sgbm)) {}
  std::string name() const override { return "sgbm"; }
  Result<cv::Mat> Compute(const cv::Mat& left, const cv::Mat& right) override {
    if (left.type() != CV_8UC1 || right.type() != CV_8UC1 || left.size() != right.size()) {
      return InvalidArgumentError("sgbm: expected two CV_8UC1 images of one size");
    }
    cv::Mat fixed;  // 1/16 px; SGBM marks invalid pixels with (min_disparity - 1) * 16.
    sgbm_->compute(left, right, fixed);
    const int invalid = (sgbm_->getMinDisparity() - 1) * 16;
    cv::Mat out(fixed.size(), CV_32FC1);
    for (int v = 0; v < fixed.rows; ++v) {
      const int16_t* s = fixed.ptr<int16_t>(v);
      float* d = out.ptr<float>(v);
      for (int u = 0; u < fixed.cols; ++u) d[u] = s[u] <= invalid ? NAN : s[u] / 16.0f;
    }
    return out;
  }

 private:
  cv::Ptr<cv::StereoSGBM> sgbm_;
};

class OnnxBackend : public DisparityBackend {
 public:
  OnnxBackend(cv::dnn::Net net, OnnxOptions o) : net_(std::move(net)), o_(std::move(o)) {}
  std::string name() const override { return "onnx"; }
  Result<cv::Mat> Compute(const cv::Mat& left, const cv::Mat& right) override {
    if (left.type() != CV_8UC1 || right.type() != CV_8UC1 || left.size() != right.size()) {
      return InvalidArgumentError("onnx: expected two CV_8UC1 images of one size");
    }
    const int W = o_.input_width > 0 ? o_.input_width : left.cols, H = o_.input_height > 0 ? o_.input_height : left.rows;
    cv::Mat l = left, r = right;
    if (l.cols != W || l.rows != H) {
      cv::resize(left, l, cv::Size(W, H), 0, 0, cv::INTER_AREA);
      cv::resize(right, r, cv::Size(W, H), 0, 0, cv::INTER_AREA);
    }
    const int shape[] = {1, 2, H, W};
    cv::Mat blob(4, shape, CV_32F);
    l.convertTo(cv::Mat(H, W, CV_32F, blob.ptr<float>(0, 0)), CV_32F, 1.0 / 255);
    r.convertTo(cv::Mat(H, W, CV_32F, blob.ptr<float>(0, 1)), CV_32F, 1.0 / 255);
    cv::Mat output;
    try {
      net_.setInput(blob);
      output = net_.forward();
    } catch (const cv::Exception& e) {
      return InternalError("onnx: " + o_.model + ": inference failed: " + e.what());
    }
    // [1, H, W, 1] (HITNet); [1, 1, H, W] and [1, H, W] carry the same numbers in the same order.
    if (output.total() != static_cast<size_t>(W) * H || output.type() != CV_32F) {
      std::string dims;
      for (int i = 0; i < output.dims; ++i) dims += (i ? "x" : "") + std::to_string(output.size[i]);
      return InvalidArgumentError("onnx: " + o_.model + ": output is " + dims + ", expected 1x" + std::to_string(H) + "x" + std::to_string(W) + "x1 float disparity");
    }
    cv::Mat disp = cv::Mat(H, W, CV_32F, output.ptr<float>()).clone();
    if (W != left.cols || H != left.rows) {
      cv::resize(disp, disp, left.size(), 0, 0, cv::INTER_LINEAR);
      disp *= static_cast<double>(left.cols) / W;  // Disparity is in pixels of the network's width.
    }
    if (o_.speckle_window > 0) {
      cv::Mat fixed;
      disp.convertTo(fixed, CV_16S, 16.0);
      cv::filterSpeckles(fixed, -16, o_.speckle_window, o_.speckle_range * 16.0);
      for (int v = 0; v < disp.rows; ++v) {
        for (int u = 0; u < disp.cols; ++u) {
          if (fixed.at<int16_t>(v, u) == -16) disp.at<float>(v, u) = NAN;
        }
      }
    }
    for (float& d : cv::Mat_<float>(disp)) {
      if (!(d > 0)) d = NAN;
    }
    return disp;
  }

 private:
  cv::dnn::Net net_;
  OnnxOptions o_;
};

}  // namespace

Status SgbmOptions::Validate() const {
  if (num_disparities <= 0 || num_disparities % 16 != 0) return InvalidArgumentError("sgbm.num_disparities must be a positive multiple of 16");
  if (block_size < 1 || block_size % 2 == 0 || block_size > 21) return InvalidArgumentError("sgbm.block_size must be odd, 1..21");
  if (p1 < 0 || p2 < 0 || (p2 > 0 && p2 <= p1)) return InvalidArgumentError("sgbm.p1/p2 must be >= 0 with p2 > p1");
  if (uniqueness_ratio < 0 || speckle_window < 0 || speckle_range < 0) return InvalidArgumentError("sgbm: negative filter setting");
  return SgbmMode(mode).status();
}

Status OnnxOptions::Validate() const {
  if (target != "cpu" && target != "cuda") return InvalidArgumentError("onnx.target must be cpu or cuda, got '" + target + "'");
  if (input_width < 0 || input_height < 0) return InvalidArgumentError("onnx.input_width/height must be >= 0");
  if (speckle_window < 0 || speckle_range < 0) return InvalidArgumentError("onnx: negative speckle setting");
  return Status::Ok();
}

Result<std::unique_ptr<DisparityBackend>> CreateSgbmBackend(const SgbmOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_ASSIGN_OR_RETURN(const int mode, SgbmMode(o.mode));
  const int area = o.block_size * o.block_size;
  auto sgbm = cv::StereoSGBM::create(o.min_disparity, o.num_disparities, o.block_size, o.p1 > 0 ? o.p1 : 8 * area,
                                     o.p2 > 0 ? o.p2 : 32 * area, o.disp12_max_diff, o.pre_filter_cap, o.uniqueness_ratio,
                                     o.speckle_window, o.speckle_range, mode);
  return std::unique_ptr<DisparityBackend>(new SgbmBackend(sgbm));
}

Result<std::unique_ptr<DisparityBackend>> CreateOnnxBackend(const OnnxOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  if (o.model.empty()) return InvalidArgumentError("onnx.model: no model file given (--model)");
  if (!std::ifstream(o.model).good()) return NotFoundError("onnx.model: cannot open '" + o.model + "'");
  cv::dnn::Net net;
  try {
    net = cv::dnn::readNetFromONNX(o.model);
  } catch (const cv::Exception& e) {
    return ParseError(o.model + ": not a model OpenCV DNN can load: " + e.what());
  }
  if (net.empty()) return ParseError(o.model + ": OpenCV DNN loaded an empty network");
  if (o.target == "cuda") {
    const auto targets = cv::dnn::getAvailableTargets(cv::dnn::DNN_BACKEND_CUDA);
    if (targets.empty()) return FailedPreconditionError("onnx.target cuda: this OpenCV has no CUDA DNN backend (use target: cpu)");
    net.setPreferableBackend(cv::dnn::DNN_BACKEND_CUDA);
    net.setPreferableTarget(cv::dnn::DNN_TARGET_CUDA);
  } else {
    net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  }
  return std::unique_ptr<DisparityBackend>(new OnnxBackend(std::move(net), o));
}

}  // namespace omni::depth
