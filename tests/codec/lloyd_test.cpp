// The Voronoi tessellation's priority queue (codec/lloyd.h): Dijkstra needs every pop to return the
// smallest key present, with pushes interleaved (each key at least the last one popped).
#include <gtest/gtest.h>

#include <functional>
#include <queue>
#include <random>

#include "codec/lloyd.h"

namespace ooc::codec {
namespace {

// Runs a Dijkstra-like sequence against std::priority_queue: pops, and after each pop a few pushes of
// the popped key plus a random non-negative step (zero steps included: zero-length edges).
void check_against_reference(double width, double largest, double step_scale, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> step(0.0, step_scale);
  BucketQueue queue;
  queue.reset(width, largest);
  std::priority_queue<double, std::vector<double>, std::greater<>> reference;
  for (int i = 0; i < 50; ++i) {
    const double key = step(rng) * 10;
    queue.push(key, static_cast<uint32_t>(i));
    reference.push(key);
  }
  uint32_t next_value = 50;
  double last = 0;
  while (!reference.empty()) {
    ASSERT_FALSE(queue.empty());
    const auto [key, value] = queue.pop();
    ASSERT_EQ(key, reference.top()) << "pop " << next_value;
    ASSERT_GE(key, last);
    last = key;
    reference.pop();
    if (next_value < 20000) {
      const int pushes = static_cast<int>(rng() % 4);
      for (int p = 0; p < pushes; ++p) {
        const double k = key + (rng() % 5 == 0 ? 0.0 : step(rng));
        queue.push(k, next_value++);
        reference.push(k);
      }
    }
  }
  EXPECT_TRUE(queue.empty());
}

TEST(BucketQueue, PopsTheSmallestKeyWithPushesInterleaved) {
  check_against_reference(1.0, 1e5, 1.0, 1);      // steps about a bucket wide
  check_against_reference(1.0, 1e5, 0.01, 2);     // most pushes land in the bucket being popped
  check_against_reference(0.001, 1e9, 100.0, 3);  // most pushes skip many buckets
  check_against_reference(1.0, 10.0, 5.0, 4);     // most keys past the last bucket
}

TEST(BucketQueue, ClearEmptiesItForTheNextRun) {
  BucketQueue queue;
  queue.reset(0.5, 100);
  for (uint32_t i = 0; i < 100; ++i) queue.push(i * 0.37, i);
  for (int i = 0; i < 10; ++i) queue.pop();
  queue.clear();
  EXPECT_TRUE(queue.empty());
  queue.push(0.25, 7);
  queue.push(0.0, 8);
  EXPECT_EQ(queue.pop(), std::make_pair(0.0, 8u));
  EXPECT_EQ(queue.pop(), std::make_pair(0.25, 7u));
  EXPECT_TRUE(queue.empty());
}

}  // namespace
}  // namespace ooc::codec
