omni_add_benchmark(camera_bench SOURCES camera_bench.cc DEPS omni::core opencv_core opencv_ccalib)
target_include_directories(camera_bench PRIVATE ${OpenCV_INCLUDE_DIRS})
# Our own main (a table of ratios at the end), so drop benchmark_main.
get_target_property(_libs camera_bench LINK_LIBRARIES)
list(REMOVE_ITEM _libs benchmark::benchmark_main)
set_property(TARGET camera_bench PROPERTY LINK_LIBRARIES ${_libs})
