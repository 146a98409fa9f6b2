find_package(PkgConfig REQUIRED)
find_package(ZLIB REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
find_package(BZip2 REQUIRED)  # ROS 1 bags' bz2 chunks.
find_package(SQLite3 REQUIRED)  # ROS 2 bags' .db3 storage.

omni_add_library(formats
  SOURCES
    src/compression.cc
    src/euroc.cc
    src/feature_tracks.cc
    src/grey_image.cc
    src/io.cc
    src/log.cc
    src/log_tools.cc
    src/mcap_reader.cc
    src/mcap_records.cc
    src/mcap_writer.cc
    src/pointcloud_io.cc
    src/pointcloud_ply.cc
    src/pointcloud_pcd.cc
    src/pointcloud_las.cc
    src/depth_exr.cc
    src/ros2_messages.cc
    src/scene_messages.cc
    src/ros2bag.cc
    src/bag_images.cc
    src/rosbag.cc
    src/rosbag_import.cc
    src/trajectory_io.cc
  PUBLIC_DEPS omni::core
  PRIVATE_DEPS ZLIB::ZLIB BZip2::BZip2 SQLite::SQLite3 PkgConfig::ZSTD PkgConfig::LZ4 nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs opencv_imgproc OpenEXR::OpenEXR)
target_include_directories(omni_formats PRIVATE ${OpenCV_INCLUDE_DIRS})
