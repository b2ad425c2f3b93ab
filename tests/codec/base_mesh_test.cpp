// The base mesh as the dual of the Voronoi regions (codec/base_mesh.h), and its "ears": a triangle over
// three consecutive samples of one boundary curve. The patch across the curve may make the same
// triangle, and the two weld into a pillow (an edge with four triangles), so ears are flipped away
// where the quad across their inner edge allows it.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>

#include "codec/base_mesh.h"
#include "codec/patch_surface.h"

namespace ooc::codec {
namespace {

using Edge = std::pair<uint32_t, uint32_t>;
Edge undirected(uint32_t a, uint32_t b) { return {std::min(a, b), std::max(a, b)}; }

// An n x n grid on [0, n-1]^2, quads split along (i, j)-(i+1, j+1), labelled by the nearest seed
// (ties to the smaller index): a discrete Voronoi tessellation.
struct Grid {
  int n;
  std::vector<Vec3f> positions;
  std::vector<Triangle> triangles;
  uint32_t at(int i, int j) const { return static_cast<uint32_t>(j * n + i); }
  explicit Grid(int size) : n(size) {
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) positions.push_back({float(i), float(j), 0.0f});
    for (int j = 0; j + 1 < n; ++j)
      for (int i = 0; i + 1 < n; ++i) {
        triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
        triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
      }
  }
  std::vector<uint32_t> nearest(const std::vector<Vec3d>& seeds) const {
    std::vector<uint32_t> label(positions.size());
    for (size_t v = 0; v < positions.size(); ++v) {
      double best = 1e300;
      for (uint32_t s = 0; s < seeds.size(); ++s) {
        const double d = squared_length(Vec3d(positions[v]) - seeds[s]);
        if (d < best) {
          best = d;
          label[v] = s;
        }
      }
    }
    return label;
  }
};

// Ears of `tris` against the curve of each boundary edge.
int count_ears(const std::vector<Triangle>& tris, const std::vector<std::pair<uint32_t, uint32_t>>& boundary,
               const std::vector<int>& curves) {
  std::map<Edge, int> curve_of;
  for (size_t i = 0; i < boundary.size(); ++i) curve_of[undirected(boundary[i].first, boundary[i].second)] = curves[i];
  int ears = 0;
  for (const Triangle& t : tris) {
    int on[3];
    for (int k = 0; k < 3; ++k) {
      const auto it = curve_of.find(undirected(t[k], t[(k + 1) % 3]));
      on[k] = it == curve_of.end() ? -1 : it->second;
    }
    for (int k = 0; k < 3; ++k) ears += on[k] >= 0 && on[k] == on[(k + 1) % 3];
  }
  return ears;
}

int valence(const std::vector<Triangle>& tris, uint32_t v) {
  std::set<uint32_t> around;
  for (const Triangle& t : tris)
    if (std::find(t.begin(), t.end(), v) != t.end())
      for (uint32_t w : t)
        if (w != v) around.insert(w);
  return static_cast<int>(around.size());
}

TEST(BaseMesh, EarsAtTheCornersOfOneCurveAreFlippedSoThatEveryCornerReachesTheInside) {
  // A 9 x 9 square: ten samples on its boundary (one closed curve) and one seed inside. Each corner
  // sample's region meets only its two neighbours on the curve: the plain dual has an ear there.
  const Grid grid(9);
  const PatchSurface surface(grid.positions, grid.triangles);
  const std::vector<Vec3d> seeds{{0, 0, 0}, {3, 0, 0}, {4, 0, 0}, {5, 0, 0}, {8, 0, 0}, {8, 4, 0},
                                 {8, 8, 0}, {4, 8, 0}, {0, 8, 0}, {0, 4, 0}, {4, 4, 0}};
  std::vector<std::pair<uint32_t, uint32_t>> boundary;
  for (uint32_t s = 0; s < 10; ++s) boundary.push_back({s, (s + 1) % 10});
  const std::vector<int> one_curve(10, 0);
  const DualMesh dual = build_dual(surface, grid.nearest(seeds), seeds, boundary, one_curve, 1);
  ASSERT_TRUE(dual.ok()) << dual.problem;
  EXPECT_EQ(dual.ears_flipped, 4u);
  EXPECT_EQ(dual.ears, 0u);
  EXPECT_EQ(count_ears(dual.triangles, boundary, one_curve), 0);
  for (uint32_t corner : {0u, 4u, 6u, 8u}) EXPECT_EQ(valence(dual.triangles, corner), 3) << corner;
  // V - E + F = 1 (a disc) and every triangle counter-clockwise, like the grid.
  for (const Triangle& t : dual.triangles) {
    const Vec3d n = cross(seeds[t[1]] - seeds[t[0]], seeds[t[2]] - seeds[t[0]]);
    EXPECT_GT(n.z, 0) << t[0] << " " << t[1] << " " << t[2];
  }

  // Each side its own curve: the corners are where curves meet, not ears; nothing is flipped.
  const std::vector<int> four_curves{0, 0, 0, 0, 1, 1, 2, 2, 3, 3};
  const DualMesh sides = build_dual(surface, grid.nearest(seeds), seeds, boundary, four_curves, 1);
  ASSERT_TRUE(sides.ok()) << sides.problem;
  EXPECT_EQ(sides.ears_flipped, 0u);
  EXPECT_EQ(sides.ears, 0u);
  EXPECT_EQ(valence(sides.triangles, 0), 2);
}

TEST(BaseMesh, AnEarThatNoFlipRemovesIsKeptAndCounted) {
  // Four samples on one closed curve and no seed inside: two ears whichever the diagonal.
  const Grid grid(5);
  const PatchSurface surface(grid.positions, grid.triangles);
  const std::vector<Vec3d> seeds{{0, 0, 0}, {4, 0, 0}, {4, 4, 0}, {0, 4, 0}};
  const std::vector<std::pair<uint32_t, uint32_t>> boundary{{0, 1}, {1, 2}, {2, 3}, {3, 0}};
  const DualMesh dual = build_dual(surface, grid.nearest(seeds), seeds, boundary, {0, 0, 0, 0}, 1);
  ASSERT_TRUE(dual.ok()) << dual.problem;
  EXPECT_EQ(dual.triangles.size(), 2u);
  EXPECT_EQ(dual.ears_flipped, 0u);
  EXPECT_EQ(dual.ears, 2u);
}

TEST(BaseMesh, AFlipThatWouldFoldIsNotMade) {
  // The corner sample (8, 8) moved to (12, 2): the ear (8,4)-(12,2)-(4,8) still turns the right way,
  // but the quad with (4, 4) across its inner edge is not convex at (8, 4), and the flip would turn the
  // new triangle (8,4)-(12,2)-(4,4) over.
  const Grid grid(9);
  const PatchSurface surface(grid.positions, grid.triangles);
  std::vector<Vec3d> seeds{{0, 0, 0}, {3, 0, 0}, {4, 0, 0}, {5, 0, 0}, {8, 0, 0}, {8, 4, 0},
                           {8, 8, 0}, {4, 8, 0}, {0, 8, 0}, {0, 4, 0}, {4, 4, 0}};
  std::vector<std::pair<uint32_t, uint32_t>> boundary;
  for (uint32_t s = 0; s < 10; ++s) boundary.push_back({s, (s + 1) % 10});
  const std::vector<uint32_t> label = grid.nearest(seeds);
  seeds[6] = {12, 2, 0};  // positions given to the flip test; the regions stay those of the square
  const DualMesh dual = build_dual(surface, label, seeds, boundary, std::vector<int>(10, 0), 1);
  ASSERT_TRUE(dual.ok()) << dual.problem;
  EXPECT_EQ(dual.ears_flipped, 3u);
  EXPECT_EQ(dual.ears, 1u);
  EXPECT_EQ(valence(dual.triangles, 6), 2);
}

}  // namespace
}  // namespace ooc::codec
