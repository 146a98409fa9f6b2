omni_add_library(core
  SOURCES
    src/camera.cc
    src/csv.cc
    src/file_util.cc
    src/logging.cc
    src/options.cc
    src/rig.cc
    src/se3.cc
    src/status.cc
    src/time.cc
  PUBLIC_DEPS Eigen3::Eigen yaml-cpp fmt::fmt
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
