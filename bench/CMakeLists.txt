# Benchmarks end with a table of ratios against a baseline measured in the same run, so they use
# their own main (bench_table.h) instead of benchmark_main.
function(omni_add_table_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  omni_target_defaults(${name})
endfunction()

omni_add_table_benchmark(camera_bench SOURCES camera_bench.cc DEPS omni::core opencv_core opencv_ccalib)
target_include_directories(camera_bench PRIVATE ${OpenCV_INCLUDE_DIRS})
omni_add_table_benchmark(mcap_bench SOURCES mcap_bench.cc DEPS omni::formats ZLIB::ZLIB)
omni_add_table_benchmark(eval_bench SOURCES eval_bench.cc DEPS omni::evaluation ${PCL_LIBRARIES})
target_include_directories(eval_bench SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
omni_add_table_benchmark(sim_bench SOURCES sim_bench.cc DEPS omni::sim)
omni_add_table_benchmark(depth_bench SOURCES depth_bench.cc DEPS omni::depth omni::sim)
omni_add_table_benchmark(recorder_bench SOURCES recorder_bench.cc DEPS omni::recorder)
