cmake_minimum_required(VERSION 3.22)
project(OmniKit VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: users reprocess long logs, so an unoptimized build is never what they want.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(OMNI_BUILD_TESTS "Build the unit and end-to-end tests" ON)
option(OMNI_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
option(OMNI_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(OMNI_SANITIZE_THREAD "Build with ThreadSanitizer (scripts/test --tsan)" OFF)
if(OMNI_SANITIZE AND OMNI_SANITIZE_THREAD)
  message(FATAL_ERROR "OMNI_SANITIZE (ASan) and OMNI_SANITIZE_THREAD (TSan) cannot be combined")
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(OmniHelpers)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenEXR 3 REQUIRED)
# PCL's kd-trees, normals and ICP, for evaluation only (its heavy parts, VTK/visualization, are not requested).
find_package(PCL 1.10 REQUIRED COMPONENTS common kdtree search features registration)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d ccalib imgcodecs dnn video features2d)

add_subdirectory(core)
add_subdirectory(formats)
add_subdirectory(evaluation)
add_subdirectory(sim)
add_subdirectory(batch_depth)
add_subdirectory(batch_vio)
add_subdirectory(batch)
add_subdirectory(firmware)
add_subdirectory(recorder)
add_subdirectory(live)
add_subdirectory(apps)

include(OmniInstall)

if(OMNI_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

if(OMNI_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
