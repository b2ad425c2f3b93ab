// The base mesh as the dual of the Voronoi regions (codec/base_mesh.h): an "ear" (a triangle over three
// consecutive samples of one boundary curve) is refused while ears are forbidden, with a repair vertex
// inside the patch where the three regions meet, and accepted otherwise. Two patches across a seam
// could each make the ear and weld into a pillow (an edge with four triangles).
#include <gtest/gtest.h>

#include <algorithm>

#include "codec/base_mesh.h"
#include "codec/patch_surface.h"

namespace ooc::codec {
namespace {

TEST(BaseMesh, AnEarOnOneCurveIsRefusedWithARepairVertexWhereItsRegionsMeet) {
  // A 5 x 5 grid; vertex (i, j) is j * 5 + i; quads split along (i, j)-(i+1, j+1).
  std::vector<Vec3f> positions;
  for (int j = 0; j < 5; ++j)
    for (int i = 0; i < 5; ++i) positions.push_back({float(i), float(j), 0.0f});
  std::vector<Triangle> triangles;
  auto at = [](int i, int j) { return static_cast<uint32_t>(j * 5 + i); };
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i) {
      triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  const PatchSurface surface(positions, triangles);
  // Regions: a (0) left of x = 2 in rows 0-1 and (2, 1); b (1) the single bottom vertex (2, 0); c (2)
  // right of it in rows 0-1; d (3) rows 2-4. Triangle (2,0)-(3,1)-(2,1) sees b, c and a.
  std::vector<uint32_t> label(positions.size(), 3);
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 5; ++i) label[at(i, j)] = i < 2 || (i == 2 && j == 1) ? 0 : 2;
  label[at(2, 0)] = 1;
  // One closed boundary curve through the samples a, b, c, d.
  const std::vector<std::pair<uint32_t, uint32_t>> boundary{{0, 1}, {1, 2}, {2, 3}, {3, 0}};
  const std::vector<int> curves{0, 0, 0, 0};

  const DualMesh forbidden = build_dual(surface, label, 4, boundary, curves, 1, /*forbid_ears=*/true);
  const bool has_ear = std::find(forbidden.triangles.begin(), forbidden.triangles.end(), Triangle{0, 1, 2}) != forbidden.triangles.end();
  ASSERT_TRUE(has_ear);
  EXPECT_FALSE(forbidden.ok());
  // Interior vertices where the regions of each ear meet: (3, 1) for a-b-c (and (2, 1) for c-d-a, the
  // other ear of this four-sample curve).
  EXPECT_TRUE(std::binary_search(forbidden.repair_vertices.begin(), forbidden.repair_vertices.end(), at(3, 1)));
  for (uint32_t v : forbidden.repair_vertices) EXPECT_FALSE(surface.on_boundary(v)) << v;
  for (uint32_t r : {0u, 1u, 2u}) EXPECT_TRUE(std::binary_search(forbidden.bad_regions.begin(), forbidden.bad_regions.end(), r)) << r;

  const DualMesh allowed = build_dual(surface, label, 4, boundary, curves, 1, /*forbid_ears=*/false);
  EXPECT_TRUE(allowed.repair_vertices.empty());
  EXPECT_EQ(allowed.problem.find("two edges on one boundary curve"), std::string::npos) << allowed.problem;
  // On different curves the same triangle is a corner, not an ear.
  const DualMesh corner = build_dual(surface, label, 4, boundary, {0, 1, 1, 0}, 1, true);
  EXPECT_TRUE(corner.repair_vertices.empty());
  EXPECT_EQ(corner.problem.find("two edges on one boundary curve"), std::string::npos) << corner.problem;
}

}  // namespace
}  // namespace ooc::codec
