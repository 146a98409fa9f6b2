#include "omni/core/time.h"

#include <algorithm>

#include <cmath>
#include <cstdlib>
#include <limits>

namespace omni {

int64_t SecondsToNs(double seconds) { return static_cast<int64_t>(std::llround(seconds * 1e9)); }

Result<int64_t> ParseDecimalScaled(std::string_view text, int scale_exponent, int* decimals) {
  const std::string original(text);
  auto fail = [&](const std::string& why) {
    return InvalidArgumentError("cannot read '" + original + "' as " +
                                (scale_exponent == 9 ? "seconds" : scale_exponent == 0 ? "an integer" : "a number") + ": " +
                                why);
  };
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t' || text.back() == '\r')) text.remove_suffix(1);
  if (text.empty()) return fail("empty");
  bool negative = false;
  if (text.front() == '-' || text.front() == '+') {
    negative = text.front() == '-';
    text.remove_prefix(1);
  }
  // Mantissa: its significant digits (leading zeros dropped) and how many stood after the point.
  std::string digits;
  int frac_len = 0;
  bool seen_digit = false, seen_point = false;
  size_t i = 0;
  for (; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '.') {
      if (seen_point) return fail("two decimal points");
      seen_point = true;
    } else if (c >= '0' && c <= '9') {
      seen_digit = true;
      if (seen_point) ++frac_len;
      if (!digits.empty() || c != '0') digits.push_back(c);
      if (frac_len > 100000) return fail("too many digits");
    } else {
      break;
    }
  }
  if (!seen_digit) return fail("no digits");
  // Exponent: e/E, an optional sign, at least one digit (kept as an integer, bounded).
  int64_t exponent = 0;
  if (i < text.size() && (text[i] == 'e' || text[i] == 'E')) {
    ++i;
    bool exp_negative = false;
    if (i < text.size() && (text[i] == '-' || text[i] == '+')) exp_negative = text[i++] == '-';
    const size_t exp_start = i;
    for (; i < text.size() && text[i] >= '0' && text[i] <= '9'; ++i) {
      exponent = std::min<int64_t>(exponent * 10 + (text[i] - '0'), 1'000'000);
    }
    if (i == exp_start) return fail("exponent without digits");
    if (exp_negative) exponent = -exponent;
  }
  if (i != text.size()) return fail("not a number");
  // The value is digits * 10^(exponent - frac_len); scaled, digits * 10^shift.
  const int64_t places = frac_len - exponent;
  if (decimals) *decimals = static_cast<int>(std::clamp<int64_t>(places, -1'000'000, 1'000'000));
  const int64_t shift = exponent - frac_len + scale_exponent;
  const int64_t kept = static_cast<int64_t>(digits.size()) + std::min<int64_t>(shift, 0);  // Digits left of the cut.
  uint64_t value = 0;
  constexpr uint64_t kLimit = static_cast<uint64_t>(std::numeric_limits<int64_t>::max());
  auto push = [&](int d) {
    if (value > (kLimit - d) / 10) return false;
    value = value * 10 + d;
    return true;
  };
  for (int64_t k = 0; k < kept; ++k) {
    if (!push(digits[k] - '0')) return fail("out of the int64 range");
  }
  for (int64_t k = 0; k < shift && !digits.empty(); ++k) {
    if (!push(0)) return fail("out of the int64 range");
  }
  // Rounded half away from zero on the first digit cut off.
  if (kept >= 0 && kept < static_cast<int64_t>(digits.size()) && digits[kept] >= '5') {
    if (value == kLimit) return fail("out of the int64 range");
    ++value;
  }
  const int64_t v = static_cast<int64_t>(value);
  return negative ? -v : v;
}

Result<int64_t> ParseSecondsToNs(std::string_view text, int* decimals) {
  return ParseDecimalScaled(text, 9, decimals);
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
