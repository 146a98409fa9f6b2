// CRC-32 of the log formats (MCAP's chunk, data and summary CRCs): the folded carry-less
// multiplication path against a bit-at-a-time reference of the polynomial's definition, over
// every length and alignment around its block boundaries and from any starting CRC.
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "omni/formats/io.h"

namespace omni::formats {
namespace {

// The definition: reflected polynomial 0xEDB88320, register preset to ~crc, result inverted.
uint32_t BitwiseCrc32(uint32_t crc, const uint8_t* p, size_t n) {
  uint32_t c = ~crc;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int b = 0; b < 8; ++b) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return ~c;
}

std::vector<uint8_t> RandomBytes(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<uint8_t> v(n);
  for (auto& b : v) b = static_cast<uint8_t>(rng());
  return v;
}

TEST(Crc32, CheckValue) {
  const std::string s = "123456789";
  EXPECT_EQ(Crc32(s.data(), s.size()), 0xCBF43926u);  // The catalogue's check value of CRC-32/ISO-HDLC.
  EXPECT_EQ(Crc32(nullptr, 0), 0u);
}

TEST(Crc32, EveryLengthAndAlignmentMatchesTheDefinition) {
  const std::vector<uint8_t> data = RandomBytes(2048 + 64, 1);
  std::mt19937 rng(2);
  // Lengths from below the folding threshold through several 64-byte blocks plus every tail.
  for (size_t n = 0; n <= 1100; ++n) {
    const size_t offset = n % 17;
    const uint32_t start = n % 3 == 0 ? 0u : static_cast<uint32_t>(rng());
    ASSERT_EQ(Crc32Update(start, data.data() + offset, n), BitwiseCrc32(start, data.data() + offset, n)) << "length " << n << " offset " << offset;
  }
}

TEST(Crc32, LargeBuffersAndSplitUpdates) {
  const std::vector<uint8_t> data = RandomBytes((4u << 20) + 13, 3);
  const uint32_t whole = BitwiseCrc32(0, data.data(), data.size());
  EXPECT_EQ(Crc32(data.data(), data.size()), whole);
  // Any split gives the same CRC, and Combine joins two pieces' CRCs.
  for (size_t cut : {size_t{1}, size_t{255}, size_t{256}, size_t{4097}, data.size() / 2, data.size() - 3}) {
    const uint32_t a = Crc32(data.data(), cut);
    EXPECT_EQ(Crc32Update(a, data.data() + cut, data.size() - cut), whole) << "cut " << cut;
    EXPECT_EQ(Crc32Combine(a, Crc32(data.data() + cut, data.size() - cut), data.size() - cut), whole) << "cut " << cut;
  }
  // A flipped bit anywhere changes it.
  std::vector<uint8_t> bad = data;
  bad[bad.size() / 3] ^= 0x10;
  EXPECT_NE(Crc32(bad.data(), bad.size()), whole);
}

}  // namespace
}  // namespace omni::formats
