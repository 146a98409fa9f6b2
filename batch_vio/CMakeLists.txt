find_package(Ceres REQUIRED)
omni_add_library(vio
  SOURCES
    src/batch_vio.cc
    src/estimator.cc
    src/estimator_factors.cc
    src/estimator_marginalization.cc
    src/frontend.cc
    src/lucas_kanade.cc
    src/translation_ransac.cc
    src/imu_preintegration.cc
    src/window_solver.cc
  PUBLIC_DEPS omni::core omni::formats ${OpenCV_LIBS}
  PRIVATE_DEPS Ceres::ceres)
# The Lucas-Kanade kernel's helpers pass 32-byte vectors by value, all inlined into one function
# per code path: no call crosses the ABI that -Wpsabi warns about.
set_source_files_properties(src/lucas_kanade.cc PROPERTIES COMPILE_OPTIONS -Wno-psabi)
