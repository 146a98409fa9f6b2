find_package(Ceres REQUIRED)
omni_add_library(vio
  SOURCES
    src/batch_vio.cc
    src/estimator.cc
    src/frontend.cc
    src/imu_preintegration.cc
    src/window_solver.cc
  PUBLIC_DEPS omni::core omni::formats ${OpenCV_LIBS}
  PRIVATE_DEPS Ceres::ceres)
