# Helpers shared by every module: one for libraries, one for tests, one for benchmarks.
# Flags are set per target (never globally) so that a module's warnings never leak into others.

# The repository root, for tests that reference ../shared/data relative to it.
set(OMNI_SOURCE_ROOT ${CMAKE_CURRENT_LIST_DIR}/..)
get_filename_component(OMNI_SOURCE_ROOT ${OMNI_SOURCE_ROOT} ABSOLUTE)

function(omni_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  target_compile_definitions(${target} PRIVATE $<$<CONFIG:Debug>:EIGEN_INITIALIZE_MATRICES_BY_NAN>)
  if(OMNI_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                             -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
  if(OMNI_SANITIZE_THREAD)
    target_compile_options(${target} PRIVATE -fsanitize=thread -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=thread)
  endif()
endfunction()

# omni_add_library(<module> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# Creates omni_<module> with the alias omni::<module>, headers in <module>/include.
function(omni_add_library module)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  set(target omni_${module})
  add_library(${target} STATIC ${ARG_SOURCES})
  add_library(omni::${module} ALIAS ${target})
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                               $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME ${module})
  omni_target_defaults(${target})
  omni_install_library(${target})
endfunction()

# Installs a module's archive and headers into the OmniKit export set (OmniKit::<module> for
# find_package(OmniKit) users; cmake/OmniKitConfig.cmake.in finds the dependencies).
function(omni_install_library target)
  install(TARGETS ${target} EXPORT OmniKitTargets COMPONENT dev
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
endfunction()

# omni_add_test(<name> SOURCES ... DEPS ... [LABELS ...])
# One GoogleTest executable per subject, registered with ctest test by test, run from the
# repository root so that ../shared/data paths resolve as the tests write them.
function(omni_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} omni_test_support GTest::gtest GTest::gtest_main)
  omni_target_defaults(${name})
  gtest_discover_tests(${name} WORKING_DIRECTORY ${OMNI_SOURCE_ROOT}
                       PROPERTIES LABELS "${ARG_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()
