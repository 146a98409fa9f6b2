#include "omni/core/logging.h"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace omni {
namespace {

std::atomic<LogLevel> g_level{LogLevel::kInfo};
std::mutex g_mutex;  // Guards g_sink and serializes emission.
LogSink g_sink;

void DefaultSink(LogLevel level, std::string_view message) {
  std::fprintf(stderr, "[%s] %.*s\n", ToString(level), static_cast<int>(message.size()), message.data());
}

}  // namespace

const char* ToString(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug: return "debug";
    case LogLevel::kInfo: return "info";
    case LogLevel::kWarning: return "warning";
    case LogLevel::kError: return "error";
    case LogLevel::kOff: return "off";
  }
  return "unknown";
}

Result<LogLevel> LogLevelFromString(std::string_view name) {
  for (LogLevel level : {LogLevel::kDebug, LogLevel::kInfo, LogLevel::kWarning, LogLevel::kError, LogLevel::kOff}) {
    if (name == ToString(level)) return level;
  }
  return InvalidArgumentError("unknown log level '" + std::string(name) +
                              "' (expected debug, info, warning, error or off)");
}

void SetLogSink(LogSink sink) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_sink = std::move(sink);
}

void SetLogLevel(LogLevel level) { g_level.store(level); }
LogLevel GetLogLevel() { return g_level.load(); }

void LogMessage(LogLevel level, std::string_view message) {
  if (level < g_level.load()) return;
  std::lock_guard<std::mutex> lock(g_mutex);
  if (g_sink) {
    g_sink(level, message);
  } else {
    DefaultSink(level, message);
  }
}

}  // namespace omni
