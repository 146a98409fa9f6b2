include(GoogleTest)

add_library(omni_test_support STATIC support/test_data.cc)
target_include_directories(omni_test_support PUBLIC support)
target_link_libraries(omni_test_support PUBLIC GTest::gtest)

omni_add_test(core_status_test SOURCES core/status_test.cc core/time_test.cc core/logging_test.cc core/file_util_test.cc DEPS omni::core LABELS core)
omni_add_test(core_se3_test SOURCES core/se3_test.cc DEPS omni::core LABELS core)
omni_add_test(core_options_test SOURCES core/options_test.cc core/csv_test.cc DEPS omni::core LABELS core)
omni_add_test(core_camera_test SOURCES core/camera_test.cc DEPS omni::core LABELS core)
omni_add_test(core_camera_opencv_test SOURCES core/camera_opencv_test.cc
              DEPS omni::core opencv_core opencv_calib3d opencv_ccalib LABELS core)
target_include_directories(core_camera_opencv_test PRIVATE ${OpenCV_INCLUDE_DIRS})
omni_add_test(core_rig_test SOURCES core/rig_test.cc DEPS omni::core LABELS core)
omni_add_test(core_remap_test SOURCES core/remap_test.cc DEPS omni::core opencv_core opencv_imgproc LABELS core)
target_include_directories(core_remap_test PRIVATE ${OpenCV_INCLUDE_DIRS})

omni_add_test(apps_cli_test SOURCES apps/cli_test.cc DEPS omni::core omni::formats nlohmann_json::nlohmann_json LABELS apps)
target_compile_definitions(apps_cli_test PRIVATE OMNI_BINARY="$<TARGET_FILE:omni>")
add_dependencies(apps_cli_test omni)
omni_add_test(apps_first_hour_test SOURCES apps/first_hour_test.cc DEPS omni::core omni::formats nlohmann_json::nlohmann_json LABELS apps)
target_compile_definitions(apps_first_hour_test PRIVATE OMNI_BINARY="$<TARGET_FILE:omni>")
add_dependencies(apps_first_hour_test omni)
omni_add_test(apps_skipped_message_test SOURCES apps/skipped_message_test.cc DEPS omni::formats LABELS apps)
target_compile_definitions(apps_skipped_message_test PRIVATE OMNI_BINARY="$<TARGET_FILE:omni>")
add_dependencies(apps_skipped_message_test omni)

omni_add_test(formats_mcap_conformance_test SOURCES formats/mcap_conformance_test.cc
              DEPS omni::formats nlohmann_json::nlohmann_json LABELS formats)
omni_add_test(formats_mcap_test SOURCES formats/mcap_test.cc DEPS omni::formats LABELS formats)
omni_add_test(formats_ros2_messages_test SOURCES formats/ros2_messages_test.cc DEPS omni::formats LABELS formats)
omni_add_test(formats_log_test SOURCES formats/log_test.cc DEPS omni::formats LABELS formats)
omni_add_test(formats_crc_test SOURCES formats/crc_test.cc DEPS omni::formats LABELS formats)
omni_add_test(formats_log_tools_test SOURCES formats/log_tools_test.cc
              DEPS omni::formats nlohmann_json::nlohmann_json LABELS formats)
omni_add_test(formats_euroc_test SOURCES formats/euroc_test.cc DEPS omni::formats LABELS formats)
omni_add_test(formats_trajectory_io_test SOURCES formats/trajectory_io_test.cc DEPS omni::formats LABELS formats)
omni_add_test(formats_pointcloud_io_test SOURCES formats/pointcloud_io_test.cc DEPS omni::formats LABELS formats)

find_program(OMNI_CLANGXX NAMES clang++ clang++-14)
if(NOT OMNI_CLANGXX)
  message(WARNING "clang++ not found: the fuzz_parsers test is not registered (scripts/setup installs clang)")
endif()
# The fuzzers' findings and seeds (tests/fuzz_regressions/<target>/), replayed through each target's
# entry point as a normal test; scripts/fuzz runs the fuzzers themselves (clang + libFuzzer).
set(fuzz_deps_pointcloud omni::formats)
set(fuzz_deps_trajectory omni::formats)
set(fuzz_deps_rosbag omni::formats)
set(fuzz_deps_calibration omni::core)
set(fuzz_deps_mavlink omni::recorder)
set(fuzz_deps_wire omni::firmware)
set(fuzz_deps_cdr omni::formats)
set(fuzz_deps_mcap omni::formats)
set(fuzz_deps_options omni::batch omni::live omni::recorder omni::vio omni::depth)
set(fuzz_deps_target omni::calibration)
set(fuzz_deps_viewer omni::viewer)
foreach(target pointcloud trajectory rosbag calibration mavlink wire cdr mcap options target viewer)
  add_executable(fuzz_replay_${target} ${OMNI_SOURCE_ROOT}/fuzz/${target}_fuzzer.cc fuzz_replay_main.cc)
  target_link_libraries(fuzz_replay_${target} PRIVATE ${fuzz_deps_${target}})
  omni_target_defaults(fuzz_replay_${target})
  add_test(NAME fuzz_replay.${target} COMMAND fuzz_replay_${target} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_regressions/${target}
           WORKING_DIRECTORY ${OMNI_SOURCE_ROOT})
  set_tests_properties(fuzz_replay.${target} PROPERTIES LABELS fuzz)
endforeach()
if(OMNI_CLANGXX)
  # Every target 20 s (11 targets: about 4 minutes plus the first clang build).
  add_test(NAME fuzz_parsers COMMAND ${OMNI_SOURCE_ROOT}/scripts/fuzz 20 WORKING_DIRECTORY ${OMNI_SOURCE_ROOT})
  set_tests_properties(fuzz_parsers PROPERTIES LABELS fuzz TIMEOUT 1200
                       ENVIRONMENT "CLANGXX=${OMNI_CLANGXX};OMNI_BUILD_DIR=${CMAKE_BINARY_DIR}")
endif()
omni_add_test(formats_mcap_interop_test SOURCES formats/mcap_interop_test.cc
              DEPS omni::formats nlohmann_json::nlohmann_json LABELS formats)
omni_add_test(formats_rosbag_test SOURCES formats/rosbag_test.cc DEPS omni::formats omni::evaluation nlohmann_json::nlohmann_json LABELS formats)
omni_add_test(evaluation_trajectory_test SOURCES evaluation/trajectory_metrics_test.cc DEPS omni::evaluation LABELS evaluation)
omni_add_test(evaluation_cloud_test SOURCES evaluation/cloud_metrics_test.cc DEPS omni::evaluation LABELS evaluation)
omni_add_test(sim_test SOURCES sim/sim_test.cc DEPS omni::sim LABELS sim)
omni_add_test(depth_sim_test SOURCES depth/depth_sim_test.cc DEPS omni::depth omni::sim omni::evaluation ${OCTOMAP_LIBRARIES} LABELS depth)
target_include_directories(depth_sim_test SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
omni_add_test(depth_virtual_stereo_test SOURCES depth/virtual_stereo_test.cc DEPS omni::depth LABELS depth)
omni_add_test(depth_mapping_test SOURCES depth/mapping_test.cc DEPS omni::depth LABELS depth)
omni_add_test(depth_onnx_backend_test SOURCES depth/onnx_backend_test.cc DEPS omni::depth LABELS depth)
omni_add_test(vio_preintegration_test SOURCES vio/preintegration_test.cc DEPS omni::vio omni::sim LABELS vio)
find_package(Ceres REQUIRED)  # The factor test reaches the internal Ceres cost functions.
omni_add_test(vio_factors_test SOURCES vio/factors_test.cc DEPS omni::vio Ceres::ceres LABELS vio)
omni_add_test(vio_schur_test SOURCES vio/schur_test.cc DEPS Eigen3::Eigen LABELS vio)
omni_add_test(vio_window_solver_test SOURCES vio/window_solver_test.cc DEPS omni::vio Ceres::ceres LABELS vio)
omni_add_test(vio_lucas_kanade_test SOURCES vio/lucas_kanade_test.cc DEPS omni::vio LABELS vio)
omni_add_test(vio_translation_ransac_test SOURCES vio/translation_ransac_test.cc DEPS omni::vio LABELS vio)
omni_add_test(vio_frontend_test SOURCES vio/frontend_test.cc DEPS omni::vio omni::sim LABELS vio)
omni_add_test(vio_batch_test SOURCES vio/batch_vio_test.cc DEPS omni::vio omni::sim omni::evaluation LABELS vio)

# Sweeps (omni::batch): parsing and planning, one job through the real binary; the end-to-end
# sweep runs locally and through a one-node Slurm on localhost (tests/batch/batch_e2e_test.sh).
omni_add_test(batch_sweep_test SOURCES batch/sweep_test.cc DEPS omni::batch nlohmann_json::nlohmann_json LABELS batch)
target_compile_definitions(batch_sweep_test PRIVATE OMNI_BINARY="$<TARGET_FILE:omni>")
add_dependencies(batch_sweep_test omni)
add_test(NAME batch.SweepLocalAndSlurm COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/batch/batch_e2e_test.sh $<TARGET_FILE:omni>
         WORKING_DIRECTORY ${OMNI_SOURCE_ROOT})
set_tests_properties(batch.SweepLocalAndSlurm PROPERTIES LABELS batch SKIP_RETURN_CODE 77 TIMEOUT 900)

omni_add_test(firmware_wire_test SOURCES firmware/wire_test.cc DEPS omni::firmware LABELS firmware)
# TSAN: the tests CI runs under ThreadSanitizer (scripts/test --tsan-subset): the live stages'
# threads and queues, the recorder's writer thread and its flight-controller link.
if(OMNI_TSAN_SUBSET)
  add_custom_target(omni_tsan_tests)
endif()
omni_add_test(recorder_fc_link_test SOURCES recorder/fc_link_test.cc DEPS omni::recorder util LABELS recorder TSAN "*")  # util: openpty
omni_add_test(recorder_frame_sets_test SOURCES recorder/frame_sets_test.cc DEPS omni::recorder LABELS recorder)
omni_add_test(recorder_record_writer_test SOURCES recorder/record_writer_test.cc DEPS omni::recorder LABELS recorder TSAN "*")
omni_add_test(recorder_capture_test SOURCES recorder/capture_test.cc DEPS omni::recorder opencv_core opencv_imgcodecs LABELS recorder)
target_include_directories(recorder_capture_test PRIVATE ${OpenCV_INCLUDE_DIRS})
omni_add_test(recorder_e2e_test SOURCES recorder/record_e2e_test.cc DEPS omni::recorder nlohmann_json::nlohmann_json LABELS recorder)
target_link_libraries(recorder_e2e_test PRIVATE util)  # openpty
target_compile_definitions(recorder_e2e_test PRIVATE OMNI_BINARY="$<TARGET_FILE:omni>")
add_dependencies(recorder_e2e_test omni)
# Under TSan the capture test's 5 s of real-time capture reach ~40 of the ~100 trigger edges its
# faults are placed on (stall at 30-70, IMU gap at 80): left out of the tsan.* run, not for a race.
omni_add_test(live_test SOURCES live/live_test.cc DEPS omni::live omni::recorder omni::sim omni::evaluation LABELS live
              TSAN "-Live.CaptureThroughACameraStallAnImuGapAndASlowDisk")

# Clouds written by PCL's own PCD/PLY writers, and PCL reading ours (PCL's io only in this test).
find_package(PCL 1.10 QUIET COMPONENTS io)
if(PCL_IO_FOUND)
  omni_add_test(formats_pcl_interop_test SOURCES formats/pcl_interop_test.cc DEPS omni::formats ${PCL_IO_LIBRARIES} ${PCL_COMMON_LIBRARIES} LABELS formats)
  target_include_directories(formats_pcl_interop_test SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(formats_pcl_interop_test PRIVATE ${PCL_DEFINITIONS})
else()
  message(WARNING "PCL io not found: formats_pcl_interop_test is not built (scripts/setup installs libpcl-dev)")
endif()

# Install, find_package(OmniKit) from a project of its own, the .deb into an empty dpkg root.
add_test(NAME install.PrefixFindPackageAndDeb COMMAND ${OMNI_SOURCE_ROOT}/tests/install/install_test.sh ${OMNI_SOURCE_ROOT} ${CMAKE_BINARY_DIR})
set_tests_properties(install.PrefixFindPackageAndDeb PROPERTIES LABELS install TIMEOUT 900 RUN_SERIAL ON)

omni_add_test(calibration_target_test SOURCES calibration/target_test.cc DEPS omni::calibration LABELS calibration)
omni_add_test(calibration_detector_test SOURCES calibration/detector_test.cc DEPS omni::calibration omni::sim opencv_imgcodecs opencv_ccalib LABELS calibration)
omni_add_test(calibration_intrinsics_test SOURCES calibration/intrinsics_test.cc DEPS omni::calibration omni::sim opencv_ccalib LABELS calibration)
omni_add_test(calibration_extrinsics_test SOURCES calibration/extrinsics_test.cc DEPS omni::calibration omni::sim LABELS calibration)
omni_add_test(calibration_homography_test SOURCES calibration/homography_test.cc DEPS omni::calibration opencv_calib3d LABELS calibration)
omni_add_test(calibration_reprojection_test SOURCES calibration/reprojection_test.cc DEPS omni::calibration Ceres::ceres LABELS calibration)
omni_add_test(calibration_imu_test SOURCES calibration/imu_calibration_test.cc DEPS omni::calibration omni::sim LABELS calibration)
omni_add_test(calibration_e2e_test SOURCES calibration/calib_e2e_test.cc DEPS omni::calibration omni::sim LABELS calibration)

# The documentation (issue #43): the generated reference is what the code says, the site builds
# with no broken link (mkdocs --strict), and every runnable block of the README and the guides runs
# from an empty folder outside the source tree against the built omni (one test per page, so that
# ctest -j runs pages side by side).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME docs.ReferenceIsCurrent COMMAND ${Python3_EXECUTABLE} ${OMNI_SOURCE_ROOT}/scripts/gen_reference --check)
set_tests_properties(docs.ReferenceIsCurrent PROPERTIES LABELS docs ENVIRONMENT "OMNI=$<TARGET_FILE:omni>")
add_test(NAME docs.SiteBuildsStrict COMMAND ${Python3_EXECUTABLE} ${OMNI_SOURCE_ROOT}/scripts/test_docs --site)
set_tests_properties(docs.SiteBuildsStrict PROPERTIES LABELS docs SKIP_RETURN_CODE 77)
execute_process(COMMAND ${Python3_EXECUTABLE} ${OMNI_SOURCE_ROOT}/scripts/test_docs --list OUTPUT_VARIABLE OMNI_DOC_PAGES
                OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE OMNI_DOC_PAGES_RC)
if(NOT OMNI_DOC_PAGES_RC EQUAL 0)
  message(FATAL_ERROR "scripts/test_docs --list failed: ${OMNI_DOC_PAGES}")
endif()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${OMNI_SOURCE_ROOT}/scripts/test_docs)
string(REPLACE "\n" ";" OMNI_DOC_PAGES "${OMNI_DOC_PAGES}")
foreach(page IN LISTS OMNI_DOC_PAGES)
  string(REGEX REPLACE "[/.]" "_" name "${page}")
  add_test(NAME docs.Snippets.${name} COMMAND ${Python3_EXECUTABLE} ${OMNI_SOURCE_ROOT}/scripts/test_docs --page ${page})
  set_tests_properties(docs.Snippets.${name} PROPERTIES LABELS docs TIMEOUT 900 ENVIRONMENT "OMNI_BIN_DIR=$<TARGET_FILE_DIR:omni>")
endforeach()
# A page that gains or loses runnable blocks changes the list: configure again then.
file(GLOB_RECURSE OMNI_DOC_FILES CONFIGURE_DEPENDS ${OMNI_SOURCE_ROOT}/docs/*.md)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${OMNI_SOURCE_ROOT}/README.md ${OMNI_DOC_FILES})
# The shipped Foxglove layouts are what scripts/gen_layout writes.
add_test(NAME viewer.LayoutsAreCurrent COMMAND ${Python3_EXECUTABLE} ${OMNI_SOURCE_ROOT}/scripts/gen_layout --check)
set_tests_properties(viewer.LayoutsAreCurrent PROPERTIES LABELS viewer)
omni_add_test(viewer_test SOURCES viewer/viewer_test.cc DEPS omni::viewer omni::formats nlohmann_json::nlohmann_json LABELS viewer)
target_compile_definitions(viewer_test PRIVATE OMNI_BINARY="$<TARGET_FILE:omni>")
add_dependencies(viewer_test omni)
