// The Voronoi tessellation's work list and the tessellation itself (codec/lloyd.h): buckets pop in
// order, every entry once, and the label-correcting search ends at the exact shortest distances.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <set>

#include "codec/lloyd.h"

namespace ooc::codec {
namespace {

// Pops against the pushes: every entry comes out once, and the buckets come in order (each pop's key
// at least the floor of the bucket it came from, and that floor never goes down), with pushes
// interleaved: after each pop a few pushes of the popped key plus a random non-negative step (zero
// steps included: zero-length edges).
void check_bucket_order(double width, double largest, double step_scale, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> step(0.0, step_scale);
  BucketQueue queue;
  queue.reset(width, largest);
  std::multiset<std::pair<double, uint32_t>> pending;
  for (uint32_t i = 0; i < 50; ++i) {
    const double key = step(rng) * 10;
    queue.push(key, i);
    pending.insert({key, i});
  }
  uint32_t next_value = 50;
  double floor = 0;
  while (!pending.empty()) {
    ASSERT_FALSE(queue.empty());
    const auto entry = queue.pop();
    const auto it = pending.find(entry);
    ASSERT_NE(it, pending.end()) << "popped an entry never pushed, or twice: " << entry.second;
    pending.erase(it);
    ASSERT_GE(queue.bucket_floor(), floor);
    floor = queue.bucket_floor();
    // Below the bucket's floor only by rounding of the floor itself.
    ASSERT_GE(entry.first, floor * (1 - 1e-12));
    // Nothing pending lies in an earlier bucket than the one being popped.
    if (!pending.empty()) {
      ASSERT_GE(pending.begin()->first, floor * (1 - 1e-12));
    }
    if (next_value < 20000) {
      const int pushes = static_cast<int>(rng() % 4);
      for (int p = 0; p < pushes; ++p) {
        const double k = entry.first + (rng() % 5 == 0 ? 0.0 : step(rng));
        queue.push(k, next_value);
        pending.insert({k, next_value++});
      }
    }
  }
  EXPECT_TRUE(queue.empty());
}

TEST(BucketQueue, PopsEveryEntryOnceInBucketOrderWithPushesInterleaved) {
  check_bucket_order(1.0, 1e5, 1.0, 1);      // steps about a bucket wide
  check_bucket_order(1.0, 1e5, 0.01, 2);     // most pushes land in the bucket being popped
  check_bucket_order(0.001, 1e9, 100.0, 3);  // most pushes skip many buckets
  check_bucket_order(1.0, 10.0, 5.0, 4);     // most keys past the last bucket
}

TEST(BucketQueue, ClearEmptiesItForTheNextRun) {
  BucketQueue queue;
  queue.reset(0.5, 100);
  for (uint32_t i = 0; i < 100; ++i) queue.push(i * 0.37, i);
  for (int i = 0; i < 10; ++i) queue.pop();
  queue.clear();
  EXPECT_TRUE(queue.empty());
  queue.push(0.75, 7);
  queue.push(0.0, 8);
  EXPECT_EQ(queue.pop(), std::make_pair(0.0, 8u));
  EXPECT_EQ(queue.pop(), std::make_pair(0.75, 7u));
  EXPECT_TRUE(queue.empty());
}

// The tessellation is the exact fixed point of the relaxation, whatever order the buckets pop in: no
// edge improves any vertex (a shorter sum, or an equal sum from a smaller seed index), and every
// vertex's distance is reached exactly, through a neighbour or from a seed's triangle. On a bumpy grid
// with zero-length edges (duplicate vertices) and curvature weights, from many seeds.
TEST(Voronoi, IsTheExactFixedPointOfTheRelaxation) {
  const int n = 60;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> bump(-0.3f, 0.3f);
  std::vector<Vec3f> positions;
  std::vector<Triangle> triangles;
  auto at = [&](int i, int j) { return static_cast<uint32_t>(j * n + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) positions.push_back({float(i), float(j), bump(rng)});
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  // Every tenth row's vertices get a twin at the same place, joined by a zero-area sliver pair.
  for (int i = 0; i + 1 < n; i += 10) {
    const auto twin = static_cast<uint32_t>(positions.size());
    positions.push_back(positions[at(i, 30)]);
    triangles.push_back({at(i, 30), twin, at(i + 1, 30)});
  }
  const PatchSurface surface(positions, triangles);
  Voronoi voronoi(surface, 1.0);
  std::vector<Seed> seeds;
  for (int k = 0; k < 40; ++k) {
    const auto t = static_cast<uint32_t>(rng() % triangles.size());
    const Triangle& tri = triangles[t];
    seeds.push_back({(Vec3d(positions[tri[0]]) + Vec3d(positions[tri[1]]) + Vec3d(positions[tri[2]])) / 3.0, t, false, false});
  }
  // A few seeds on one triangle: their ties decide by index.
  seeds.push_back(seeds[3]);
  seeds.push_back(seeds[5]);
  voronoi.compute(seeds, {});
  // A seed's start distances: to its triangle's corners, in the metric (as the tessellation computes them).
  std::vector<double> start(surface.vertex_count(), std::numeric_limits<double>::infinity());
  for (const Seed& s : seeds)
    for (uint32_t v : triangles[s.triangle])
      start[v] = std::min(start[v], length(surface.position(v) - s.position) * std::sqrt(voronoi.density(v)));
  uint32_t reached_from_neighbour = 0;
  for (uint32_t v = 0; v < surface.vertex_count(); ++v) {
    ASSERT_LT(voronoi.label(v), seeds.size()) << "vertex " << v;
    bool exact = false;
    for (uint32_t i = surface.neighbour_begin(v); i < surface.neighbour_end(v); ++i) {
      const uint32_t w = surface.neighbour(i);
      const double through = voronoi.distance(v) + voronoi.edge_cost(i);
      ASSERT_GE(through, voronoi.distance(w)) << "edge " << v << "-" << w << " improves " << w;
      if (through == voronoi.distance(w)) {
        ASSERT_GE(voronoi.label(v), voronoi.label(w)) << "edge " << v << "-" << w;
      }
    }
    // Reached exactly: some neighbour's distance plus the edge, or a seed's start (up to the rounding of
    // the weight's square root here).
    for (uint32_t i = surface.neighbour_begin(v); i < surface.neighbour_end(v) && !exact; ++i) {
      const uint32_t u = surface.neighbour(i);
      for (uint32_t k = surface.neighbour_begin(u); k < surface.neighbour_end(u); ++k)
        if (surface.neighbour(k) == v && voronoi.distance(u) + voronoi.edge_cost(k) == voronoi.distance(v)) exact = true;
    }
    if (exact) {
      ++reached_from_neighbour;
    } else {
      EXPECT_NEAR(voronoi.distance(v), start[v], 1e-12 * (1 + start[v])) << "vertex " << v;
    }
  }
  EXPECT_GT(reached_from_neighbour, surface.vertex_count() * 9 / 10);
}

}  // namespace
}  // namespace ooc::codec
