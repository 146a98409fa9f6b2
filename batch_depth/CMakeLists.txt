find_package(octomap REQUIRED)
find_package(Threads REQUIRED)
omni_add_library(depth
  SOURCES
    src/batch_depth.cc
    src/depth_estimator.cc
    src/disparity.cc
    src/mapping.cc
    src/virtual_stereo.cc
  PUBLIC_DEPS omni::core omni::formats ${OpenCV_LIBS}
  PRIVATE_DEPS ${OCTOMAP_LIBRARIES} Threads::Threads)
target_include_directories(omni_depth SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
