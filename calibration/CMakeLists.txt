# Rig calibration from recordings of a target: AprilGrid / checkerboard detection (OpenCV aruco),
# per-camera intrinsics, camera-camera extrinsics (Ceres). OpenCV's aruco is linked here only.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d aruco)
find_package(Ceres REQUIRED)
omni_add_library(calibration
  SOURCES
    src/detections.cc
    src/detector.cc
    src/error_stats.cc
    src/extrinsics.cc
    src/homography.cc
    src/imu_calibration.cc
    src/intrinsics.cc
    src/report.cc
    src/rig_calibration.cc
    src/rig_comparison.cc
    src/target.cc
    src/target_print.cc
    src/undistorted_refinement.cc
  PUBLIC_DEPS omni::core omni::formats omni::evaluation opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_calib3d opencv_aruco nlohmann_json::nlohmann_json Ceres::ceres)
target_include_directories(omni_calibration SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
