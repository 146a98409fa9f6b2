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

# The ThreadSanitizer subset (OMNI_TSAN_SUBSET, CI's `scripts/test --tsan-subset`): the threaded
# modules below are built a second time instrumented (omni_<module>_tsan), and the tests that
# ask for it (omni_add_test TSAN) a second time against them and the ordinary build of every
# other module (uninstrumented: their internals are not checked, their locks are, through the
# pthread interceptors). A few minutes on top of a release build, where the full debug-tsan
# tree (scripts/test --tsan) takes ~20.
option(OMNI_TSAN_SUBSET "Also build the threaded modules and their tests with ThreadSanitizer (<module>_tsan)" OFF)
set(OMNI_TSAN_MODULES live recorder)

# A dependency list with the instrumented twin of each threaded module.
function(omni_tsan_deps out)
  set(deps)
  foreach(d ${ARGN})
    string(REGEX REPLACE "^omni::" "" m "${d}")
    if(NOT m STREQUAL d AND m IN_LIST OMNI_TSAN_MODULES)
      list(APPEND deps omni_${m}_tsan)
    else()
      list(APPEND deps ${d})
    endif()
  endforeach()
  set(${out} ${deps} PARENT_SCOPE)
endfunction()

function(omni_tsan_flags target)
  target_compile_options(${target} PRIVATE -fsanitize=thread -fno-omit-frame-pointer -g1)
  target_link_options(${target} PRIVATE -fsanitize=thread)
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
  if(OMNI_TSAN_SUBSET AND module IN_LIST OMNI_TSAN_MODULES)
    omni_tsan_deps(public ${ARG_PUBLIC_DEPS})
    omni_tsan_deps(private ${ARG_PRIVATE_DEPS})
    add_library(${target}_tsan STATIC ${ARG_SOURCES})
    target_include_directories(${target}_tsan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_link_libraries(${target}_tsan PUBLIC ${public} PRIVATE ${private})
    target_compile_options(${target}_tsan PRIVATE -Wall -Wextra -Wpedantic)
    omni_tsan_flags(${target}_tsan)
  endif()
endfunction()

# Installs a module's archive and headers into the OmniKit export set (OmniKit::<module> for
# find_package(OmniKit) users; cmake/OmniKitConfig.cmake.in finds the dependencies).
function(omni_install_library target)
  install(TARGETS ${target} EXPORT OmniKitTargets COMPONENT dev
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
endfunction()

# omni_add_test(<name> SOURCES ... DEPS ... [LABELS ...] [TSAN <gtest filter>])
# One GoogleTest executable per subject, registered with ctest test by test, run from the
# repository root so that ../shared/data paths resolve as the tests write them. TSAN: with
# OMNI_TSAN_SUBSET, also <name>_tsan against the instrumented modules, its tests matching the
# filter registered as tsan.<Suite>.<Test> under the label tsan.
function(omni_add_test name)
  cmake_parse_arguments(ARG "" "TSAN" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} omni_test_support GTest::gtest GTest::gtest_main)
  omni_target_defaults(${name})
  gtest_discover_tests(${name} WORKING_DIRECTORY ${OMNI_SOURCE_ROOT}
                       PROPERTIES LABELS "${ARG_LABELS}" DISCOVERY_TIMEOUT 60)
  if(OMNI_TSAN_SUBSET AND ARG_TSAN)
    omni_tsan_deps(deps ${ARG_DEPS})
    add_executable(${name}_tsan ${ARG_SOURCES})
    target_link_libraries(${name}_tsan PRIVATE ${deps} omni_test_support GTest::gtest GTest::gtest_main)
    target_compile_options(${name}_tsan PRIVATE -Wall -Wextra -Wpedantic)
    omni_tsan_flags(${name}_tsan)
    add_dependencies(omni_tsan_tests ${name}_tsan)
    gtest_discover_tests(${name}_tsan WORKING_DIRECTORY ${OMNI_SOURCE_ROOT} TEST_PREFIX "tsan." TEST_FILTER "${ARG_TSAN}"
                         PROPERTIES LABELS tsan ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1 second_deadlock_stack=1 suppressions=${OMNI_SOURCE_ROOT}/tests/tsan.supp" DISCOVERY_TIMEOUT 60)
  endif()
endfunction()
