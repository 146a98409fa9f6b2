# The recorder (issue #8): cameras (V4L2), trigger (libgpiod), the flight-controller link
# (serial, MAVLink 2, clock mapping), frame-set assembly, the writer, and `omni record`'s pipeline.
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
omni_add_library(recorder
  SOURCES
    src/clock_sync.cc
    src/frame_sets.cc
    src/gpio_trigger.cc
    src/imu_link.cc
    src/mavlink.cc
    src/mavlink_link.cc
    src/record_writer.cc
    src/recorder.cc
    src/replay_rig.cc
    src/serial.cc
    src/sources.cc
    src/v4l2_camera.cc
  PUBLIC_DEPS omni::core omni::formats omni::firmware Threads::Threads
  PRIVATE_DEPS PkgConfig::GPIOD opencv_core opencv_imgcodecs)
target_include_directories(omni_recorder PRIVATE ${OpenCV_INCLUDE_DIRS})
