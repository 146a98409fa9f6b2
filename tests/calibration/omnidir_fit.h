#pragma once
// OpenCV's MEI calibration (cv::omnidir::calibrate) on OmniKit's corners, for the tests that hold
// OmniKit's intrinsics against it.
#include <gtest/gtest.h>
#include <opencv2/ccalib/omnidir.hpp>

#include <memory>
#include <vector>

#include "omni/calibration/intrinsics.h"

namespace omni::testing {

// OpenCV's MEI calibration (cv::omnidir::calibrate) on the same corners: its model and rms.
struct OpenCvFit {
  std::unique_ptr<CameraModel> model;
  double rms = 0;
  std::vector<int> views;  // The views it used (it drops those its initialisation fails on).
};
inline OpenCvFit OmnidirCalibrate(const calibration::CalibrationTarget& t, const calibration::CameraViews& views) {
  std::vector<cv::Mat> object, image;
  std::vector<int> index;
  for (size_t n = 0; n < views.views.size(); ++n) {
    const calibration::TargetObservation& v = views.views[n];
    if (v.ids.size() < 12) continue;
    index.push_back(static_cast<int>(n));
    cv::Mat o(1, static_cast<int>(v.ids.size()), CV_64FC3), p(1, static_cast<int>(v.ids.size()), CV_64FC2);
    for (size_t i = 0; i < v.ids.size(); ++i) {
      const Eigen::Vector3d q = t.Point(v.ids[i]);
      o.at<cv::Vec3d>(0, static_cast<int>(i)) = cv::Vec3d(q.x(), q.y(), q.z());
      p.at<cv::Vec2d>(0, static_cast<int>(i)) = cv::Vec2d(v.corners[i].x(), v.corners[i].y());
    }
    object.push_back(o);
    image.push_back(p);
  }
  cv::Mat K, xi, D, idx;
  std::vector<cv::Mat> rvecs, tvecs;
  OpenCvFit fit;
  try {
    fit.rms = cv::omnidir::calibrate(object, image, cv::Size(views.width, views.height), K, xi, D, rvecs, tvecs, cv::omnidir::CALIB_FIX_SKEW,
                                     cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 300, 1e-10), idx);
  } catch (const cv::Exception& e) {
    ADD_FAILURE() << "cv::omnidir::calibrate: " << e.what();
    return fit;
  }
  for (size_t i = 0; i < idx.total(); ++i) fit.views.push_back(index[idx.at<int>(static_cast<int>(i))]);
  Eigen::VectorXd k(9);
  k << xi.at<double>(0), K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2), K.at<double>(1, 2), D.at<double>(0), D.at<double>(1), D.at<double>(2),
      D.at<double>(3);
  Result<std::unique_ptr<CameraModel>> m = CameraModel::Create(CameraModelType::kMeiRadtan, k, views.width, views.height);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  if (m.ok()) fit.model = std::move(*m);
  return fit;
}

}  // namespace omni::testing
