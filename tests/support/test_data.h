#pragma once
// Helpers for tests that read ../shared/data (real calibrations, EuRoC, MCAP conformance files).
// Tests run from the repository root (see cmake/OmniHelpers.cmake), so paths are written relative
// to it, exactly as the data's READMEs name them. Where the data is absent (a user's fresh clone)
// the test is skipped with a message saying what is missing.

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <string>

namespace omni::testing {

inline bool PathExists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

// "../shared/data/<relative>".
inline std::string SharedData(const std::string& relative) { return "../shared/data/" + relative; }

// A fresh, empty temporary folder for one test, removed when the test process exits normally
// (OMNI_KEEP_TEST_DIRS=1 keeps it).
std::string MakeTempDir();

// Runs a shell command; returns its exit code and stores stdout and stderr together in *output.
int RunCommand(const std::string& command, std::string* output);

// `BINARY ARGS` (a test's OMNI_BINARY): its exit code, and stdout and stderr together.
struct CommandRun {
  int exit_code = 0;
  std::string output;
};
inline CommandRun RunBinary(const std::string& binary, const std::string& args) {
  CommandRun r;
  r.exit_code = RunCommand(binary + " " + args, &r.output);
  return r;
}

}  // namespace omni::testing

// Skips the current test when a shared-data path is missing.
#define OMNI_REQUIRE_DATA(path)                                                                                                            \
  do {                                                                                                                                     \
    if (!::omni::testing::PathExists(path)) {                                                                                              \
      GTEST_SKIP() << "shared test data not found: " << (path) << " (CI provides ../shared/data beside the checkout; this test needs it)"; \
    }                                                                                                                                      \
  } while (false)
