# The recorder's sources (issue #8, in progress): the flight-controller link (serial, MAVLink 2,
# clock mapping); cameras (V4L2), trigger (libgpiod) and the writer come next.
omni_add_library(recorder
  SOURCES
    src/clock_sync.cc
    src/frame_sets.cc
    src/imu_link.cc
    src/mavlink.cc
    src/serial.cc
  PUBLIC_DEPS omni::core omni::firmware)
