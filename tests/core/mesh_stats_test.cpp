#include "ooc/mesh_io.h"
#include "ooc/mesh_stats.h"
#include "ooc/synth.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

TriangleMesh two_tetrahedra_sharing_a_vertex() {
  TriangleMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {-1, 0, 0}, {0, -1, 0}, {0, 0, -1}};
  // Two closed tetrahedra glued at vertex 0: a non-manifold vertex, manifold edges.
  m.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}, {0, 4, 5}, {0, 6, 4}, {0, 5, 6}, {4, 6, 5}};
  return m;
}

TEST(MeshStats, ClosedTetrahedra) {
  const MeshStatistics s = compute_mesh_statistics(two_tetrahedra_sharing_a_vertex());
  EXPECT_EQ(s.edges, 12u);
  EXPECT_EQ(s.boundary_edges, 0u);
  EXPECT_EQ(s.non_manifold_edges, 0u);
  EXPECT_EQ(s.non_manifold_vertices, 1u);
  EXPECT_EQ(s.misoriented_edges, 0u);
  EXPECT_EQ(s.components, 1u);
  EXPECT_EQ(s.valence_histogram[3], 6u);
  EXPECT_EQ(s.valence_histogram[6], 1u);
}

TEST(MeshStats, MessyMesh) {
  TriangleMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {5, 5, 5}, {2, 0, 0}, {0, 0, 0}};
  m.triangles = {
      {0, 1, 2}, {1, 3, 2},  // a quad
      {1, 2, 4},             // a third face on edge 1-2: non-manifold edge
      {0, 0, 1},             // degenerate
      {0, 1, 6},             // zero area (collinear), and edge 0-1 now has 2 faces in the same direction
      {2, 1, 3},             // duplicate of face 1 with flipped orientation... (same vertex set)
  };
  const MeshStatistics s = compute_mesh_statistics(m);
  EXPECT_EQ(s.degenerate_triangles, 1u);
  EXPECT_EQ(s.zero_area_triangles, 1u);
  EXPECT_EQ(s.duplicate_triangles, 1u);
  EXPECT_GE(s.non_manifold_edges, 1u);
  EXPECT_GE(s.misoriented_edges, 1u);
  EXPECT_EQ(s.unreferenced_vertices, 2u);  // 5 and 7
  EXPECT_EQ(s.duplicate_positions, 1u);    // 7 sits on 0
  EXPECT_EQ(s.components, 1u);
}

TEST(MeshStats, SpilledBucketsGiveTheSameAnswer) {
  ScratchDir dir;
  SynthOptions o;
  o.faces = 400000;
  o.holes = 4;
  write_synthetic_ply(dir.file("m.ply"), o, false);
  MeshStatsOptions in_memory;
  MeshStatsOptions spilled;
  spilled.memory_bytes = 1 << 20;  // forces many buckets
  spilled.temp_dir = dir.path();
  const MeshStatistics a = compute_mesh_statistics(dir.file("m.ply"), in_memory);
  const MeshStatistics b = compute_mesh_statistics(dir.file("m.ply"), spilled);
  EXPECT_EQ(a.edges, b.edges);
  EXPECT_EQ(a.boundary_edges, b.boundary_edges);
  EXPECT_EQ(a.boundary_loops, b.boundary_loops);
  EXPECT_EQ(a.non_manifold_vertices, b.non_manifold_vertices);
  EXPECT_EQ(a.components, b.components);
  EXPECT_EQ(a.valence_histogram, b.valence_histogram);
  EXPECT_EQ(b.boundary_loops, 4u);
  EXPECT_EQ(list_dir(dir.path()), std::vector<std::string>{"m.ply"}) << "spill files removed";
}

// Every count that a file's statistics and an in-memory mesh's share, field by field.
void expect_same_counts(const MeshStatistics& a, const MeshStatistics& b) {
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(a.unreferenced_vertices, b.unreferenced_vertices);
  EXPECT_EQ(a.degenerate_triangles, b.degenerate_triangles);
  EXPECT_EQ(a.zero_area_triangles, b.zero_area_triangles);
  EXPECT_EQ(a.duplicate_triangles, b.duplicate_triangles);
  EXPECT_EQ(a.edges, b.edges);
  EXPECT_EQ(a.boundary_edges, b.boundary_edges);
  EXPECT_EQ(a.non_manifold_edges, b.non_manifold_edges);
  EXPECT_EQ(a.misoriented_edges, b.misoriented_edges);
  EXPECT_EQ(a.non_manifold_vertices, b.non_manifold_vertices);
  EXPECT_EQ(a.components, b.components);
  EXPECT_EQ(a.boundary_loops, b.boundary_loops);
  EXPECT_EQ(a.duplicate_positions, b.duplicate_positions);
  EXPECT_EQ(a.valence_histogram, b.valence_histogram);
}

// A mesh in memory finds its corners through a vertex-to-triangle table instead of storing (or
// spilling) them: the same statistics as its file's, for a messy mesh and for a sphere with holes
// under a budget that would spill a file's corners, and nothing written beside it.
TEST(MeshStats, AMeshInMemoryCountsAsItsFileDoes) {
  ScratchDir dir;
  TriangleMesh messy;
  messy.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {5, 5, 5}, {2, 0, 0}, {0, 0, 0}, {3, 3, 3}, {4, 3, 3}, {3, 4, 3}};
  messy.triangles = {{0, 1, 2}, {1, 3, 2}, {1, 2, 4}, {0, 0, 1}, {0, 1, 6}, {2, 1, 3}, {8, 9, 10}, {10, 9, 8}, {4, 4, 4}};
  write_ply(dir.file("messy.ply"), messy);
  const MeshStatistics from_file = compute_mesh_statistics(dir.file("messy.ply"));
  const MeshStatistics from_memory = compute_mesh_statistics(messy);
  expect_same_counts(from_file, from_memory);
  EXPECT_EQ(from_memory.components, 2u);  // the quad with its faces, and the triangle given both ways (5 and 7: unreferenced)
  EXPECT_EQ(from_memory.degenerate_triangles, 2u);

  SynthOptions o;
  o.faces = 400000;
  o.holes = 4;
  write_synthetic_ply(dir.file("m.ply"), o, false);
  MeshStatsOptions small;
  small.memory_bytes = 1 << 20;  // a file's corners would spill into many buckets
  small.temp_dir = dir.path();
  const MeshStatistics whole = compute_mesh_statistics(dir.file("m.ply"));
  const MeshStatistics loaded = compute_mesh_statistics(load_mesh(dir.file("m.ply")), small);
  expect_same_counts(whole, loaded);
  EXPECT_EQ(loaded.boundary_loops, 4u);
  EXPECT_EQ(list_dir(dir.path()), (std::vector<std::string>{"m.ply", "messy.ply"}));
}

}  // namespace
}  // namespace ooc::test
