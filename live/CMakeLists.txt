# The live mode (issue #9): the batch kernels on threads fed as data arrives, MAVLink ODOMETRY out.
find_package(Threads REQUIRED)
omni_add_library(live
  SOURCES
    src/live.cc
    src/stages.cc
    src/results_writer.cc
    src/odometry_sink.cc
    src/depth_stage.cc
    src/vio_stage.cc
    src/status_reporter.cc
    src/replay_source.cc
  PUBLIC_DEPS omni::core omni::formats omni::vio omni::depth
  PRIVATE_DEPS omni::recorder omni::viewer Threads::Threads)
