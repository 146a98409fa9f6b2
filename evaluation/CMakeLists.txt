omni_add_library(evaluation
  SOURCES
    src/svg.cc
    src/trajectory_eval.cc
    src/trajectory_metrics.cc
  PUBLIC_DEPS omni::core omni::formats
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
