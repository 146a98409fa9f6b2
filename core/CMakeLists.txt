omni_add_library(core
  SOURCES
    src/camera.cc
    src/csv.cc
    src/data_files.cc
    src/file_util.cc
    src/logging.cc
    src/options.cc
    src/remap.cc
    src/rig.cc
    src/se3.cc
    src/status.cc
    src/time.cc
  PUBLIC_DEPS Eigen3::Eigen yaml-cpp fmt::fmt
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
# Where data_files.cc looks for the shipped hw/ files: the install prefix's share/omnikit (found
# from the executable's own path, so the install is relocatable) and this source tree.
set_source_files_properties(src/data_files.cc PROPERTIES COMPILE_DEFINITIONS
  "OMNI_SOURCE_DATA_DIR=\"${OMNI_SOURCE_ROOT}\";OMNI_INSTALL_DATA_SUBDIR=\"${CMAKE_INSTALL_DATADIR}/omnikit\";OMNI_INSTALL_TOOL_SUBDIR=\"${CMAKE_INSTALL_LIBEXECDIR}/omnikit\";OMNI_VERSION=\"${PROJECT_VERSION}\"")
