#include "omni/core/time.h"

#include <gtest/gtest.h>

#include <limits>

namespace omni {
namespace {

TEST(Time, ParseSecondsIsExact) {
  // An epoch stamp that a double cannot hold to the nanosecond.
  auto t = ParseSecondsToNs("1403715273.262142976");
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(*t, 1403715273262142976LL);
  EXPECT_EQ(*ParseSecondsToNs("12"), 12 * kNsPerSecond);
  EXPECT_EQ(*ParseSecondsToNs("-0.5"), -500000000);
  EXPECT_EQ(*ParseSecondsToNs(" 0.000000001 "), 1);
  EXPECT_EQ(*ParseSecondsToNs("1.0000000005"), 1000000001);   // Rounded half away from zero.
  EXPECT_EQ(*ParseSecondsToNs("1.00000000049"), 1000000000);
  EXPECT_EQ(*ParseSecondsToNs(".25"), 250000000);
  EXPECT_EQ(*ParseSecondsToNs("+3"), 3 * kNsPerSecond);
}

TEST(Time, ParseSecondsReadsExponentNotationExactly) {
  // numpy's savetxt default (%.18e): 19 significant digits, exact to the nanosecond.
  int decimals = -1;
  EXPECT_EQ(*ParseSecondsToNs("1.403715529112143517e+09", &decimals), 1403715529112143517LL);
  EXPECT_EQ(decimals, 9);
  // Python's repr / Java: 17 digits, so 7 decimals of a second (100 ns).
  EXPECT_EQ(*ParseSecondsToNs("1.4037155291121435E9", &decimals), 1403715529112143500LL);
  EXPECT_EQ(decimals, 7);
  EXPECT_EQ(*ParseSecondsToNs("1403715529", &decimals), 1403715529000000000LL);
  EXPECT_EQ(decimals, 0);
  EXPECT_EQ(*ParseSecondsToNs("2.5e-3"), 2500000);
  EXPECT_EQ(*ParseSecondsToNs("-2.5E-3"), -2500000);
  EXPECT_EQ(*ParseSecondsToNs("+1e0"), kNsPerSecond);
  EXPECT_EQ(*ParseSecondsToNs("1e9"), 1'000'000'000 * kNsPerSecond);
  EXPECT_EQ(*ParseSecondsToNs("15e-10"), 2);  // 1.5 ns, half away from zero.
  EXPECT_EQ(*ParseSecondsToNs("0.00000000001e+1"), 0);
  EXPECT_EQ(*ParseSecondsToNs("1.403715529112143517499e+09"), 1403715529112143517LL);
  EXPECT_EQ(*ParseSecondsToNs("1.4037155291121435175e+09"), 1403715529112143518LL);
  EXPECT_EQ(*ParseSecondsToNs("0e99999999999"), 0);
  // The same stamps as nanoseconds (EuRoC CSV written by numpy).
  EXPECT_EQ(*ParseDecimalScaled("1.403715529112143517e+18", 0), 1403715529112143517LL);
  EXPECT_EQ(*ParseDecimalScaled("1403715529112143517", 0), 1403715529112143517LL);
}

TEST(Time, ParseSecondsRejectsBadText) {
  for (const char* bad : {"", "abc", "1.2.3", "1e", "1e+", "e5", "1e5.5", "12s", "-", "99999999999999999999", "1e10", "nan", "inf", "0x10"}) {
    auto t = ParseSecondsToNs(bad);
    EXPECT_FALSE(t.ok()) << bad;
    if (!t.ok()) {
      EXPECT_NE(t.status().message().find(std::string("'") + bad + "'"), std::string::npos);
    }
  }
}

TEST(Time, FormatRoundTrips) {
  for (int64_t t : {int64_t{0}, int64_t{1}, int64_t{-1}, int64_t{1403715273262142976}, int64_t{-1500000000},
                    std::numeric_limits<int64_t>::max() / 2}) {
    const std::string s = FormatNsAsSeconds(t);
    auto back = ParseSecondsToNs(s);
    ASSERT_TRUE(back.ok()) << s;
    EXPECT_EQ(*back, t) << s;
  }
  EXPECT_EQ(FormatNsAsSeconds(1500000000), "1.500000000");
  EXPECT_EQ(FormatNsAsSeconds(-1), "-0.000000001");
}

TEST(Time, SecondsConversionsRound) {
  EXPECT_EQ(SecondsToNs(0.1), 100000000);
  EXPECT_EQ(SecondsToNs(-2.5e-9), -3);  // llround: half away from zero.
  EXPECT_DOUBLE_EQ(NsToSeconds(1500000000), 1.5);
}

}  // namespace
}  // namespace omni
