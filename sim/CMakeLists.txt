omni_add_library(sim
  SOURCES
    src/scene.cc
    src/simulator.cc
    src/trajectory.cc
  PUBLIC_DEPS omni::core omni::formats)
find_package(Threads REQUIRED)
target_link_libraries(omni_sim PRIVATE Threads::Threads)
