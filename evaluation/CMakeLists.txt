# PCL (kd-trees, normals, ICP; found at the top level) is linked here only: no other module pays for it.
omni_add_library(evaluation
  SOURCES
    src/cloud_metrics.cc
    src/svg.cc
    src/trajectory_eval.cc
    src/trajectory_metrics.cc
  PUBLIC_DEPS omni::core omni::formats
  PRIVATE_DEPS nlohmann_json::nlohmann_json ${PCL_LIBRARIES})
target_include_directories(omni_evaluation SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(omni_evaluation PRIVATE ${PCL_DEFINITIONS})
# GCC 12 reports -Warray-bounds inside Eigen's SSE packet loads when PCL's ICP templates assign a
# Vector3f into a Matrix4f block (a known false positive of GCC 12 with Eigen 3.4); our code is not
# involved, so the warning is silenced for this one file only.
set_source_files_properties(src/cloud_metrics.cc PROPERTIES COMPILE_OPTIONS -Wno-array-bounds)
