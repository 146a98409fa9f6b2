#pragma once
// Time in OmniKit: int64_t nanoseconds on one monotonic clock per log; variable names end in _ns.
// Conversions to and from seconds are explicit and rounded, never truncated.

#include <cstdint>
#include <string>
#include <string_view>

#include "omni/core/status.h"

namespace omni {

using TimeNs = int64_t;

inline constexpr int64_t kNsPerSecond = 1'000'000'000;
inline constexpr int64_t kNsPerMillisecond = 1'000'000;

// Seconds (double) to nanoseconds, rounded to the nearest nanosecond. Doubles carry ~16
// significant digits, so epoch stamps (1.4e9 s) keep only ~0.2 us: use ParseSecondsToNs for text.
int64_t SecondsToNs(double seconds);
inline double NsToSeconds(int64_t t_ns) { return static_cast<double>(t_ns) * 1e-9; }

// Exact decimal text ("1403715273.262142976", "-0.5", "12") to nanoseconds, without passing
// through a double. Digits beyond the ninth decimal are rounded half away from zero.
// Errors (empty, non-numeric, overflow) name the offending text.
Result<int64_t> ParseSecondsToNs(std::string_view text);

// Nanoseconds to "<seconds>.<9 digits>", the exact inverse of ParseSecondsToNs.
std::string FormatNsAsSeconds(int64_t t_ns);

}  // namespace omni
