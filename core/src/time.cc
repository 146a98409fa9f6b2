#include "omni/core/time.h"

#include <cmath>
#include <cstdlib>
#include <limits>

namespace omni {

int64_t SecondsToNs(double seconds) { return static_cast<int64_t>(std::llround(seconds * 1e9)); }

Result<int64_t> ParseSecondsToNs(std::string_view text) {
  const std::string original(text);
  auto fail = [&](const char* why) {
    return InvalidArgumentError("cannot read '" + original + "' as seconds: " + why);
  };
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t' || text.back() == '\r')) {
    text.remove_suffix(1);
  }
  if (text.empty()) return fail("empty");
  bool negative = false;
  if (text.front() == '-' || text.front() == '+') {
    negative = text.front() == '-';
    text.remove_prefix(1);
  }
  // Accumulate as unsigned 128-bit-safe pieces: whole seconds and nine fractional digits.
  constexpr int64_t kMaxSeconds = std::numeric_limits<int64_t>::max() / kNsPerSecond - 1;
  int64_t whole = 0;
  int64_t frac = 0;
  int frac_digits = 0;
  bool seen_digit = false;
  bool seen_point = false;
  bool round_up = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '.') {
      if (seen_point) return fail("two decimal points");
      seen_point = true;
      continue;
    }
    if (c == 'e' || c == 'E') return fail("exponent notation is not exact; write plain decimals");
    if (c < '0' || c > '9') return fail("not a number");
    seen_digit = true;
    const int d = c - '0';
    if (!seen_point) {
      whole = whole * 10 + d;
      if (whole > kMaxSeconds) return fail("out of the int64 nanosecond range");
    } else if (frac_digits < 9) {
      frac = frac * 10 + d;
      ++frac_digits;
    } else if (frac_digits == 9) {
      round_up = d >= 5;
      ++frac_digits;
    }
  }
  if (!seen_digit) return fail("no digits");
  for (int k = std::min(frac_digits, 9); k < 9; ++k) frac *= 10;
  int64_t ns = whole * kNsPerSecond + frac + (round_up ? 1 : 0);
  return negative ? -ns : ns;
}

std::string FormatNsAsSeconds(int64_t t_ns) {
  const bool negative = t_ns < 0;
  // Work in unsigned to handle INT64_MIN.
  const uint64_t mag = negative ? static_cast<uint64_t>(-(t_ns + 1)) + 1 : static_cast<uint64_t>(t_ns);
  const uint64_t whole = mag / kNsPerSecond;
  const uint64_t frac = mag % kNsPerSecond;
  std::string frac_str = std::to_string(frac);
  frac_str.insert(0, 9 - frac_str.size(), '0');
  return (negative ? "-" : "") + std::to_string(whole) + "." + frac_str;
}

}  // namespace omni
