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

// Exact decimal text to nanoseconds, without passing through a double: plain decimals
// ("1403715273.262142976", "-0.5", "+12", ".25") and exponent notation as numpy, evo and C write it
// ("1.403715529112143517e+09", "1.4037155291121435E9"): the digits and the exponent are read as
// integers. Digits beyond the ninth decimal are rounded half away from zero. `decimals` (optional)
// receives how many decimals of a second the text carries (9 or more: exact to the nanosecond;
// 6: microseconds; negative for "1.4e9"). Errors (empty, non-numeric, overflow) name the offending text.
Result<int64_t> ParseSecondsToNs(std::string_view text, int* decimals = nullptr);

// The same exact reading for any decimal unit: text * 10^scale_exponent, rounded to an integer
// (scale 9: seconds to ns; 0: an integer such as EuRoC's ns stamps, which may come as "1.4e18").
Result<int64_t> ParseDecimalScaled(std::string_view text, int scale_exponent, int* decimals = nullptr);

// Nanoseconds to "<seconds>.<9 digits>", the exact inverse of ParseSecondsToNs.
std::string FormatNsAsSeconds(int64_t t_ns);

}  // namespace omni
