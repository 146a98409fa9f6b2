# The recorder (issue #8, in progress): the flight-controller link (serial, MAVLink 2, clock
# mapping), frame-set assembly and the writer; cameras (V4L2), trigger (libgpiod) and `omni
# record` come next.
find_package(Threads REQUIRED)
omni_add_library(recorder
  SOURCES
    src/clock_sync.cc
    src/frame_sets.cc
    src/imu_link.cc
    src/mavlink.cc
    src/record_writer.cc
    src/serial.cc
  PUBLIC_DEPS omni::core omni::formats omni::firmware Threads::Threads)
