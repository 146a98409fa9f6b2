# A user's own project linking OmniKit's kernels through find_package(OmniKit): built by
# tests/install/install_test.sh against an installed prefix (cmake --install), never the source tree.
cmake_minimum_required(VERSION 3.22)
project(omnikit_example LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(OmniKit 0.1 REQUIRED)
add_executable(omnikit_example main.cc)
target_link_libraries(omnikit_example PRIVATE OmniKit::core OmniKit::vio)
target_compile_definitions(omnikit_example PRIVATE OMNIKIT_RIG="${OmniKit_DATA_DIR}/hw/omninxt")
