#include "omni/core/logging.h"

#include <gtest/gtest.h>

#include <vector>

namespace omni {
namespace {

TEST(Logging, SinkAndLevel) {
  std::vector<std::pair<LogLevel, std::string>> got;
  SetLogSink([&](LogLevel l, std::string_view m) { got.emplace_back(l, std::string(m)); });
  SetLogLevel(LogLevel::kInfo);
  LogDebug("hidden {}", 1);
  LogInfo("camera {} of {}", 2, 4);
  LogWarning("warn");
  SetLogLevel(LogLevel::kError);
  LogWarning("hidden too");
  LogError("bad {}", "file.yaml");
  SetLogLevel(LogLevel::kInfo);
  SetLogSink(nullptr);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0].first, LogLevel::kInfo);
  EXPECT_EQ(got[0].second, "camera 2 of 4");
  EXPECT_EQ(got[2].second, "bad file.yaml");
}

TEST(Logging, LevelNames) {
  EXPECT_EQ(*LogLevelFromString("warning"), LogLevel::kWarning);
  auto bad = LogLevelFromString("loud");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("'loud'"), std::string::npos);
}

}  // namespace
}  // namespace omni
