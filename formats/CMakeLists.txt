find_package(PkgConfig REQUIRED)
find_package(ZLIB REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)

omni_add_library(formats
  SOURCES
    src/compression.cc
    src/euroc.cc
    src/io.cc
    src/log.cc
    src/log_tools.cc
    src/mcap_reader.cc
    src/mcap_records.cc
    src/mcap_writer.cc
    src/pointcloud_io.cc
    src/ros2_messages.cc
    src/trajectory_io.cc
  PUBLIC_DEPS omni::core
  PRIVATE_DEPS ZLIB::ZLIB PkgConfig::ZSTD PkgConfig::LZ4 nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs OpenEXR::OpenEXR)
target_include_directories(omni_formats PRIVATE ${OpenCV_INCLUDE_DIRS})
