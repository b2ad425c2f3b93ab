#include <algorithm>
#include <cmath>
#include <random>

#include "codec/range_coder.h"
#include "tests/test_support.h"

namespace ooc::codec {
namespace {

// Codes `bits` with one adaptive context; checks the round trip and the estimate read back; returns the bytes.
size_t code_with_one_context(const std::vector<int>& bits, Estimate estimate) {
  std::vector<uint8_t> bytes;
  RangeEncoder enc(bytes, estimate);
  BitModel m;
  for (int b : bits) enc.encode(m, b);
  enc.finish();
  RangeDecoder dec(bytes);
  EXPECT_EQ(dec.estimate(), estimate);
  BitModel d;
  for (size_t i = 0; i < bits.size(); ++i) EXPECT_EQ(dec.decode(d), bits[i]) << "bit " << i;
  EXPECT_LE(dec.position(), bytes.size());
  EXPECT_FALSE(bytes.empty());
  if (!bytes.empty()) {
    EXPECT_NE(bytes.back(), 0) << "the flush leaves no trailing zero byte";
  }
  return bytes.size();
}

double entropy_bytes(double p1, size_t n) { return -(p1 * std::log2(p1) + (1 - p1) * std::log2(1 - p1)) * double(n) / 8; }

// A stationary source: the slow estimate alone codes it within 3% of the entropy; the mixed one pays
// its fast estimate's noise, at most about 1/70 bit per decision (measured: 0.013 at p = 0.05, 0.006 at
// p = 0.01), the price of following drifting sources (below).
TEST(RangeCoder, RoundTripsAndApproachesTheEntropy) {
  for (const double p1 : {0.5, 0.2, 0.05, 0.01}) {
    std::mt19937 rng(7);
    std::bernoulli_distribution bit(p1);
    std::vector<int> bits(200000);
    for (int& b : bits) b = bit(rng);
    const double entropy = entropy_bytes(p1, bits.size());
    const size_t slow = code_with_one_context(bits, Estimate::slow);
    const size_t mixed = code_with_one_context(bits, Estimate::mixed);
    EXPECT_LT(double(slow), entropy * 1.03 + 16) << "p1 " << p1;
    EXPECT_LT(double(mixed), entropy + 0.015 * double(bits.size()) / 8 + 16) << "p1 " << p1;
    EXPECT_GT(double(std::min(slow, mixed)), entropy * 0.99) << "p1 " << p1 << ": below the entropy?";
  }
}

// A drifting source (p alternating between 0.02 and 0.4 every 500 decisions): the mixed estimate follows
// it within 10% of the piecewise entropy (measured: 8.5%); the slow one lags behind each switch (18%).
TEST(RangeCoder, FollowsADriftingSource) {
  std::mt19937 rng(11);
  std::vector<int> bits(200000);
  double entropy = 0;
  for (size_t i = 0; i < bits.size(); ++i) {
    const double p1 = (i / 500) % 2 ? 0.4 : 0.02;
    bits[i] = std::bernoulli_distribution(p1)(rng);
    entropy += entropy_bytes(p1, 1);
  }
  EXPECT_LT(double(code_with_one_context(bits, Estimate::mixed)), entropy * 1.10) << "piecewise entropy " << entropy;
  EXPECT_GT(double(code_with_one_context(bits, Estimate::slow)), entropy * 1.15) << "piecewise entropy " << entropy;
}

TEST(RangeCoder, MixedModelsAndDirectBits) {
  std::mt19937 rng(3);
  std::vector<uint8_t> bytes;
  RangeEncoder enc(bytes);
  BitModel models[8];
  struct Op {
    int model;  // -1: direct
    uint32_t value;
    int n;
  };
  std::vector<Op> ops;
  for (int i = 0; i < 50000; ++i) {
    if (rng() % 4 == 0) {
      const int n = 1 + static_cast<int>(rng() % 32);
      const uint32_t v = n == 32 ? static_cast<uint32_t>(rng()) : static_cast<uint32_t>(rng() & ((1ull << n) - 1));
      ops.push_back({-1, v, n});
      enc.encode_direct(v, n);
    } else {
      const int m = static_cast<int>(rng() % 8);
      const int b = (rng() % 10) < static_cast<unsigned>(m) ? 1 : 0;
      ops.push_back({m, static_cast<uint32_t>(b), 1});
      enc.encode(models[m], b);
    }
  }
  enc.finish();
  RangeDecoder dec(bytes);
  BitModel dm[8];
  for (const Op& op : ops) {
    if (op.model < 0) ASSERT_EQ(dec.decode_direct(op.n), op.value);
    else ASSERT_EQ(static_cast<uint32_t>(dec.decode(dm[op.model])), op.value);
  }
}

TEST(RangeCoder, EmptyStreamAndShortestFlush) {
  std::vector<uint8_t> bytes;
  RangeEncoder enc(bytes);
  enc.finish();
  EXPECT_TRUE(bytes.empty());
  // Likely zeros cost almost nothing: 1000 of them at p0 -> 1 fit in a couple of bytes.
  RangeEncoder enc2(bytes);
  BitModel m;
  for (int i = 0; i < 1000; ++i) enc2.encode(m, 0);
  enc2.finish();
  EXPECT_LE(bytes.size(), 3u);
  RangeDecoder dec(bytes);
  BitModel d;
  for (int i = 0; i < 1000; ++i) ASSERT_EQ(dec.decode(d), 0);
}

TEST(RangeCoder, TruncatedOrGarbageInputNeverReadsOutside) {
  std::vector<uint8_t> bytes;
  RangeEncoder enc(bytes);
  BitModel m;
  for (int i = 0; i < 10000; ++i) enc.encode(m, i % 3 == 0);
  enc.finish();
  // A prefix decodes exactly every decision taken before the decoder had to read past its end, and
  // a longer prefix decodes more of them.
  int previous_exact = 0;
  for (size_t keep : {size_t{0}, size_t{1}, size_t{5}, bytes.size() / 4, bytes.size() / 2, bytes.size() - 1}) {
    std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(keep));
    RangeDecoder dec(cut);
    BitModel d;
    int exact = 0;
    for (int i = 0; i < 10000; ++i) {
      const int bit = dec.decode(d);
      if (dec.overrun()) break;
      ASSERT_EQ(bit, i % 3 == 0 ? 1 : 0) << "decision " << i << " of a prefix of " << keep << " bytes";
      ++exact;
    }
    EXPECT_TRUE(dec.overrun()) << keep;
    EXPECT_LE(dec.position(), cut.size());
    EXPECT_GE(exact, previous_exact) << keep;
    previous_exact = exact;
  }
  EXPECT_GT(previous_exact, 9900) << "a stream one byte short still decodes nearly everything";
  std::vector<uint8_t> garbage(1000);
  std::mt19937 rng(1);
  for (auto& g : garbage) g = static_cast<uint8_t>(rng());
  RangeDecoder dec(garbage);
  BitModel d;
  for (int i = 0; i < 100000; ++i) dec.decode(d);
  EXPECT_TRUE(dec.overrun());
}

// Golden byte arrays, one per estimate: the bitstream format cannot change by accident.
TEST(RangeCoder, GoldenBytes) {
  for (const Estimate estimate : {Estimate::mixed, Estimate::slow}) {
    std::vector<uint8_t> bytes;
    RangeEncoder enc(bytes, estimate);
    BitModel m;
    for (int i = 0; i < 64; ++i) enc.encode(m, (i * 7) % 5 == 0);
    enc.encode_direct(0xabcd, 16);
    enc.finish();
    const std::vector<uint8_t> golden = estimate == Estimate::mixed ? std::vector<uint8_t>{0x44, 0xfb, 0x36, 0xf5, 0x80, 0x14, 0x3a, 0x4e, 0xe0}
                                                                    : std::vector<uint8_t>{0xc4, 0xf0, 0xc1, 0xfb, 0x03, 0x4b, 0xaf, 0x79, 0x40};
    EXPECT_EQ(bytes, golden) << ::testing::PrintToString(bytes);
  }
}

}  // namespace
}  // namespace ooc::codec
