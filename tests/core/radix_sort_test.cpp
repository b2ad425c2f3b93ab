#include "ooc/radix_sort.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

namespace ooc {
namespace {

// Sizes on both sides of the comparison-sort cutoff, and keys that use some digits only (the passes
// that every key shares are skipped) or all four, with many equal keys: the result must be
// std::stable_sort's, payloads included.
TEST(RadixSort, GivesStableSortsResultAtEverySizeAndKeyWidth) {
  std::mt19937_64 rng(11);
  for (size_t n : {size_t{0}, size_t{1}, size_t{100}, kRadixSortFrom - 1, kRadixSortFrom, size_t{50000}}) {
    for (uint64_t mask : {uint64_t{0}, uint64_t{0xff}, uint64_t{0xffff0000}, uint64_t{0x0000ffff0000ffff}, ~uint64_t{0}}) {
      std::vector<std::pair<uint64_t, uint32_t>> items(n);
      for (size_t i = 0; i < n; ++i) {
        // A few hundred distinct keys spread over the mask's bits, so that equal keys are common.
        const uint64_t k = (rng() % 300) * 0x9E3779B97F4A7C15ull;
        items[i] = {k & mask, static_cast<uint32_t>(i)};
      }
      std::vector<std::pair<uint64_t, uint32_t>> want = items;
      std::stable_sort(want.begin(), want.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      radix_sort_by_key(items, [](const std::pair<uint64_t, uint32_t>& x) { return x.first; });
      EXPECT_EQ(items, want) << "n " << n << " mask " << std::hex << mask;
    }
  }
}

TEST(RadixSort, SortsValuesLikeStdSortAndReusesScratch) {
  std::mt19937_64 rng(3);
  std::vector<uint64_t> scratch{1, 2, 3};  // stale contents must not leak into the result
  for (int round = 0; round < 3; ++round) {
    std::vector<uint64_t> values(20000 + 1000 * round);
    for (uint64_t& v : values) v = rng() >> (round * 20);
    std::vector<uint64_t> want = values;
    std::sort(want.begin(), want.end());
    radix_sort_by_key(values, [](uint64_t v) { return v; }, scratch);
    EXPECT_EQ(values, want) << round;
  }
  std::vector<uint64_t> values{5, 3, 9, 3};
  radix_sort(values);
  EXPECT_EQ(values, (std::vector<uint64_t>{3, 3, 5, 9}));
}

}  // namespace
}  // namespace ooc
