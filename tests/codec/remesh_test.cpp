// The semi-regular remesher: structure, topology, seams that agree at every level, determinism.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <string>
#include <utility>

#include "codec/decimate.h"
#include "codec/model_remesh.h"
#include "ooc/error.h"
#include "ooc/mesh_stats.h"
#include "ooc/surface_distance.h"
#include "ooc/synth.h"
#include "partition/partition.h"
#include "tests/partition_support.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

using codec::ModelRemesh;

// The seam vertices of a patch at a level: (seam id, param) -> position.
std::map<std::pair<uint32_t, double>, Vec3f> seam_vertices(const codec::PatchRemesh& p, int level) {
  std::map<std::pair<uint32_t, double>, Vec3f> out;
  const auto& m = p.result.mesh;
  const int k = std::min<int>(level, static_cast<int>(m.level_end.size()) - 1);
  for (uint32_t v = 0; v < m.level_end[static_cast<size_t>(k)]; ++v) {
    if (m.curve[v] < 0) continue;
    const uint32_t seam = p.seam_of_curve[static_cast<size_t>(m.curve[v])];
    if (seam == UINT32_MAX) continue;
    // Corners are listed under one of their curves only; compare the vertices strictly inside.
    const auto& curve = p.curves[static_cast<size_t>(m.curve[v])];
    if (!curve.closed && (m.param[v] == 0 || m.param[v] == curve.total())) continue;
    out[{seam, m.param[v]}] = m.positions[v];
  }
  return out;
}

void expect_seams_agree(const partition::Partition& part, const ModelRemesh& model, int levels) {
  for (const auto& seam : part.seams()) {
    for (int k = 0; k <= levels; ++k) {
      auto a = seam_vertices(model.patches[seam.patches[0]], k), b = seam_vertices(model.patches[seam.patches[1]], k);
      std::vector<std::pair<double, Vec3f>> sa, sb;
      for (const auto& [key, p] : a)
        if (key.first == seam.id) sa.push_back({key.second, p});
      for (const auto& [key, p] : b)
        if (key.first == seam.id) sb.push_back({key.second, p});
      ASSERT_EQ(sa.size(), sb.size()) << "seam " << seam.id << " level " << k;
      for (size_t i = 0; i < sa.size(); ++i) {
        EXPECT_EQ(sa[i].first, sb[i].first) << "seam " << seam.id << " level " << k << " sample " << i;
        EXPECT_EQ(0, std::memcmp(&sa[i].second, &sb[i].second, 12)) << "seam " << seam.id << " level " << k << " sample " << i;
      }
    }
  }
}

// The welded level k has the input's topology: Euler characteristic, components, boundary loops, and
// every edge oriented consistently.
void expect_welded_like_input(const ModelRemesh& model, const MeshStatistics& in, int k) {
  const MeshStatistics out = compute_mesh_statistics(codec::weld_level(model, k));
  EXPECT_EQ(out.euler_characteristic(), in.euler_characteristic()) << "level " << k;
  EXPECT_EQ(out.components, in.components) << "level " << k;
  EXPECT_EQ(out.boundary_loops, in.boundary_loops) << "level " << k;
  EXPECT_EQ(out.misoriented_edges, 0u) << "level " << k;
}

// A synthetic terrain of `faces` faces, partitioned into patches of `patch_faces` and remeshed.
struct RemeshedTerrain {
  std::string path;
  std::unique_ptr<partition::Partition> part;
  ModelRemesh model;
};
RemeshedTerrain remesh_terrain(const ScratchDir& dir, uint64_t faces, uint32_t patch_faces, int levels) {
  RemeshedTerrain t;
  SynthOptions so;
  so.shape = SynthShape::terrain;
  so.faces = faces;
  t.path = dir.file("terrain.ply");
  write_synthetic_ply(t.path, so, false);
  t.part = partition_of(t.path, dir, patch_faces);
  codec::ModelRemeshOptions o;
  o.levels = levels;
  t.model = codec::remesh_model(*t.part, o);
  return t;
}

TEST(Remesh, BunnySeamsAgreeAtEveryLevel) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const auto part = partition_of(path, dir, 20000);
  codec::ModelRemeshOptions o;
  o.levels = 4;
  const ModelRemesh model = codec::remesh_model(*part, o);
  expect_seams_agree(*part, model, 4);
}

}  // namespace
}  // namespace ooc::test

namespace ooc::test {
namespace {

// The seam polyline of one side at a level (corners included), in parameter order.
std::vector<Vec3f> seam_polyline(const codec::PatchRemesh& p, uint32_t seam_id, const std::vector<Vec3f>& positions) {
  const auto& m = p.result.mesh;
  int curve = -1;
  for (size_t c = 0; c < p.seam_of_curve.size(); ++c)
    if (p.seam_of_curve[c] == seam_id) curve = static_cast<int>(c);
  EXPECT_GE(curve, 0);
  const auto& bc = p.curves[static_cast<size_t>(curve)];
  std::vector<std::pair<double, Vec3f>> pts;
  for (uint32_t v = 0; v < positions.size(); ++v)
    if (m.curve[v] == curve && (bc.closed || (m.param[v] != 0 && m.param[v] != bc.total()))) pts.push_back({m.param[v], positions[v]});
  if (!bc.closed) {
    pts.push_back({0.0, Vec3f(bc.point_at(0.0))});
    pts.push_back({bc.total(), Vec3f(bc.point_at(bc.total()))});
  }
  std::sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Vec3f> out;
  for (const auto& [t, q] : pts) out.push_back(q);
  if (bc.closed && !out.empty()) out.push_back(out.front());
  return out;
}

double distance_to_polyline(const Vec3d& p, const std::vector<Vec3f>& line) {
  double best = 1e300;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const Vec3d a(line[i]), b(line[i + 1]);
    const Vec3d d = b - a;
    const double l2 = dot(d, d);
    const double t = l2 > 0 ? std::clamp(dot(p - a, d) / l2, 0.0, 1.0) : 0.0;
    best = std::min(best, length(p - (a + d * t)));
  }
  return best;
}

TEST(Remesh, NoCracksAtSeamsForEveryCombinationOfLevels) {
  OOC_SHARED_MESH(path, "igea.ply");
  ScratchDir dir;
  const auto part = partition_of(path, dir, 30000);
  codec::ModelRemeshOptions o;
  o.levels = 4;
  const ModelRemesh model = codec::remesh_model(*part, o);
  ASSERT_EQ(model.summary.fallbacks, 0u);
  Box3 box;
  for (const auto& p : part->patches()) box.add(p.box);
  const double tolerance = 1e-6 * box.diagonal();
  size_t checked = 0;
  for (const auto& seam : part->seams()) {
    for (int i = 0; i <= o.levels; ++i)
      for (int j = i; j <= o.levels; ++j) {
        // Patch 0 of the seam at level i, patch 1 at level j, and the other way round.
        for (int flip = 0; flip < 2; ++flip) {
          const auto& coarse = model.patches[seam.patches[flip]];
          const auto& fine = model.patches[seam.patches[1 - flip]];
          const auto& cm = coarse.result.mesh;
          const std::vector<Vec3f> coarse_pos(cm.positions.begin(), cm.positions.begin() + cm.level_end[static_cast<size_t>(i)]);
          const std::vector<Vec3f> fine_pos = codec::positions_next_to(fine, j, [&](uint32_t s) { return s == seam.id ? i : j; });
          const auto cl = seam_polyline(coarse, seam.id, coarse_pos);
          const auto fl = seam_polyline(fine, seam.id, fine_pos);
          ASSERT_EQ(cl.front(), fl.front());
          ASSERT_EQ(cl.back(), fl.back());
          // Every fine seam vertex lies on the coarse seam; every coarse one is a fine one.
          for (const Vec3f& q : fl) EXPECT_LE(distance_to_polyline(Vec3d(q), cl), tolerance) << "seam " << seam.id << " levels " << i << "," << j;
          for (const Vec3f& q : cl) EXPECT_NE(std::find(fl.begin(), fl.end(), q), fl.end()) << "seam " << seam.id << " levels " << i << "," << j;
          ++checked;
        }
      }
  }
  EXPECT_GT(checked, 100u);
}

// Per patch and welded: the semi-regular structure and the input's topology.
void expect_structure(const ModelRemesh& model, int levels) {
  for (size_t p = 0; p < model.patches.size(); ++p) {
    const auto& m = model.patches[p].result.mesh;
    if (model.patches[p].result.fallback) continue;
    for (int k = 1; k <= levels; ++k) {
      TriangleMesh level;
      level.positions.assign(m.positions.begin(), m.positions.begin() + m.level_end[static_cast<size_t>(k)]);
      level.triangles = m.faces[static_cast<size_t>(k)];
      const MeshStatistics s = compute_mesh_statistics(level);
      ASSERT_TRUE(s.manifold()) << "patch " << p << " level " << k;
      EXPECT_EQ(s.misoriented_edges, 0u);
      // Vertices added by refinement: valence 6 inside, 4 on the boundary.
      std::vector<uint32_t> valence(level.positions.size(), 0);
      std::set<std::pair<uint32_t, uint32_t>> edges;
      for (const Triangle& t : level.triangles)
        for (int e = 0; e < 3; ++e) edges.insert({std::min(t[e], t[(e + 1) % 3]), std::max(t[e], t[(e + 1) % 3])});
      for (const auto& [a, b] : edges) {
        ++valence[a];
        ++valence[b];
      }
      for (uint32_t v = m.level_end[0]; v < level.positions.size(); ++v)
        EXPECT_EQ(valence[v], m.curve[v] >= 0 ? 4u : 6u) << "patch " << p << " level " << k << " vertex " << v;
    }
  }
  for (int k = 0; k <= levels; ++k) {
    const MeshStatistics s = compute_mesh_statistics(codec::weld_level(model, k));
    EXPECT_TRUE(s.manifold()) << "welded level " << k;
  }
}

class RemeshShared : public ::testing::TestWithParam<std::string> {};

TEST_P(RemeshShared, TopologyStructureAndDeterminism) {
  OOC_SHARED_MESH(path, GetParam());
  ScratchDir dir;
  const auto part = partition_of(path, dir, 25000);
  codec::ModelRemeshOptions o;
  o.levels = 3;
  const ModelRemesh a = codec::remesh_model(*part, o);
  EXPECT_EQ(a.summary.fallbacks, 0u);
  expect_structure(a, o.levels);
  expect_seams_agree(*part, a, o.levels);
  // The welded result has the input's Euler characteristic and boundary loops.
  const MeshStatistics in = compute_mesh_statistics(path);
  const MeshStatistics out = compute_mesh_statistics(codec::weld_level(a, o.levels));
  EXPECT_EQ(out.euler_characteristic(), in.euler_characteristic());
  EXPECT_EQ(out.boundary_loops, in.boundary_loops);
  EXPECT_EQ(out.components, in.components);
  // Same input, same output, bit for bit.
  const ModelRemesh b = codec::remesh_model(*part, o);
  for (size_t p = 0; p < a.patches.size(); ++p) {
    const auto& ma = a.patches[p].result.mesh;
    const auto& mb = b.patches[p].result.mesh;
    ASSERT_EQ(ma.positions.size(), mb.positions.size());
    EXPECT_EQ(0, std::memcmp(ma.positions.data(), mb.positions.data(), ma.positions.size() * 12));
    EXPECT_EQ(ma.faces.back(), mb.faces.back());
  }
}

INSTANTIATE_TEST_SUITE_P(Readme, RemeshShared, ::testing::ValuesIn(shared_mesh_names()),
                         [](const auto& param_info) { return param_info.param.substr(0, param_info.param.find('.')); });

}  // namespace
}  // namespace ooc::test

namespace ooc::test {
namespace {

// Messy input: loose tiny pieces with zero-area faces, a non-manifold fin, a bowtie, holes, a torus
// (genus 1) and a thin sliver strip, all in a few patches.
TEST(Remesh, MessyPatchesRemeshOrFallBackWithoutLosingTopology) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 40000;
  so.shape = SynthShape::torus;
  so.holes = 3;
  write_synthetic_ply(dir.file("torus.ply"), so, false);
  TriangleMesh m = load_mesh(dir.file("torus.ply"));
  for (int i = 0; i < 30; ++i) {
    const float x = 3.0f + 0.05f * i;
    const auto b = static_cast<uint32_t>(m.positions.size());
    m.positions.push_back({x, 0, 0});
    m.positions.push_back({x + 0.02f, 0, 0});
    m.positions.push_back({x, 0.02f, 0});
    m.positions.push_back({x + 0.01f, 0, 0});  // collinear with the first two: a zero-area face
    m.triangles.push_back({b, b + 1, b + 2});
    m.triangles.push_back({b, b + 3, b + 1});
  }
  {
    const Triangle t = m.triangles[100];
    const auto apex = static_cast<uint32_t>(m.positions.size());
    m.positions.push_back(m.positions[t[0]] * 1.1f);
    m.triangles.push_back({t[0], t[1], apex});  // a fin on an existing edge: non-manifold
  }
  {
    const auto b = static_cast<uint32_t>(m.positions.size());  // a bowtie
    m.positions.insert(m.positions.end(), {{-3, 0, 0}, {-3.1f, 0.1f, 0}, {-3.1f, -0.1f, 0}, {-2.9f, 0.1f, 0}, {-2.9f, -0.1f, 0}});
    m.triangles.push_back({b, b + 1, b + 2});
    m.triangles.push_back({b, b + 3, b + 4});
  }
  {
    const auto b = static_cast<uint32_t>(m.positions.size());  // a long thin strip of slivers
    for (int i = 0; i <= 200; ++i) {
      m.positions.push_back({0.01f * i, 5, 0});
      m.positions.push_back({0.01f * i, 5.0005f, 0});
    }
    for (uint32_t i = 0; i < 200; ++i) {
      m.triangles.push_back({b + 2 * i, b + 2 * i + 2, b + 2 * i + 1});
      m.triangles.push_back({b + 2 * i + 1, b + 2 * i + 2, b + 2 * i + 3});
    }
  }
  write_ply(dir.file("messy.ply"), m);
  const auto part = partition_of(dir.file("messy.ply"), dir, 6000);
  codec::ModelRemeshOptions o;
  o.levels = 3;
  const ModelRemesh model = codec::remesh_model(*part, o);
  for (const auto& p : model.patches)
    if (p.result.fallback) {
      EXPECT_FALSE(p.result.fallback_reason.empty());
    }
  expect_seams_agree(*part, model, o.levels);
  const MeshStatistics in = compute_mesh_statistics(dir.file("messy.ply"));
  for (int k = 0; k <= o.levels; ++k) expect_welded_like_input(model, in, k);
}

}  // namespace
}  // namespace ooc::test

namespace ooc::test {
namespace {

TEST(Remesh, AdaptiveRefinementStaysConformingAndCrackFree) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const auto part = partition_of(path, dir, 25000);
  codec::ModelRemeshOptions o;
  o.levels = 4;
  const ModelRemesh uniform = codec::remesh_model(*part, o);
  o.adaptive = 5e-6;
  const ModelRemesh adaptive = codec::remesh_model(*part, o);
  expect_seams_agree(*part, adaptive, o.levels);
  const MeshStatistics in = compute_mesh_statistics(path);
  for (int k = 0; k <= o.levels; ++k) {
    const MeshStatistics s = compute_mesh_statistics(codec::weld_level(adaptive, k));
    EXPECT_TRUE(s.manifold()) << "level " << k;
    EXPECT_EQ(s.misoriented_edges, 0u);
    EXPECT_EQ(s.euler_characteristic(), in.euler_characteristic()) << "level " << k;
    EXPECT_EQ(s.boundary_loops, in.boundary_loops) << "level " << k;
  }
  // Fewer vertices than uniform refinement, and every refined triangle met the mass threshold or lies
  // in the band along the boundary (checked through the count: strictly between base and uniform).
  const auto nu = codec::weld_level(uniform, o.levels).positions.size();
  const auto na = codec::weld_level(adaptive, o.levels).positions.size();
  EXPECT_LT(na, nu * 3 / 4);
  EXPECT_GT(na, codec::weld_level(adaptive, 0).positions.size());
}

}  // namespace
}  // namespace ooc::test

namespace ooc::test {
namespace {

// A remesh of 4 levels without snapping (the fidelity rounds' and the base's own effect) or, with
// thin_part_rounds 0, seeds in the thin parts of the base; its PSNR and finest vertex count.
std::pair<double, size_t> thin_part_remesh(const std::string& path, const partition::Partition& part, int fidelity_rounds, int thin_part_rounds) {
  codec::ModelRemeshOptions mo;
  mo.levels = 4;
  mo.fidelity_rounds = fidelity_rounds;
  mo.thin_part_rounds = thin_part_rounds;
  mo.snap_distance = 0;
  const ModelRemesh model = codec::remesh_model(part, mo);
  const TriangleMesh finest = codec::weld_level(model, 4);
  CompareOptions co;
  co.samples = 200000;
  return {compare_meshes(load_mesh(path), finest, co).psnr_rms, finest.positions.size()};
}

// Without fidelity rounds, the remesh of the mesh at `path` is under `without_under` dB with no seeds in
// thin parts and over `with_over` with them, at the same vertex count within 3%.
void expect_thin_part_seeds_reach(const std::string& path, double without_under, double with_over) {
  ScratchDir dir;
  const auto part = partition_of(path, dir, 65536);
  const auto [without, without_vertices] = thin_part_remesh(path, *part, 0, 0);
  const auto [with, with_vertices] = thin_part_remesh(path, *part, 0, 4);
  EXPECT_LT(without, without_under);
  EXPECT_GT(with, with_over) << without;
  EXPECT_NEAR(double(with_vertices), double(without_vertices), 0.03 * double(without_vertices));
}

// A thin extremity (the horse's ears) that the base mesh cuts off is caught by the fidelity rounds:
// seeds at the input vertices farthest from the finished mesh, and the patch remeshed again. (The
// base's own seeds in thin parts, below, catch these ears first: they are off here.)
TEST(Remesh, FidelityRoundsReachThinExtremities) {
  OOC_SHARED_MESH(path, "horse.ply");
  ScratchDir dir;
  const auto part = partition_of(path, dir, 65536);
  const double without = thin_part_remesh(path, *part, 0, 0).first, with = thin_part_remesh(path, *part, 2, 0).first;
  EXPECT_LT(without, 72.0);
  EXPECT_GT(with, 74.5);
}

// Regions that wrap around the horse's ears (a seed on one side, the region reaching around the rim)
// get seeds in the base mesh's repairs, and as many seeds leave the flattest regions: without fidelity
// rounds the remesh comes from under 72 dB (69.7) to over 78 (76.2 without the folded triangles' seeds),
// at the same vertex count within 3%.
TEST(Remesh, SeedsInThinPartsReachThinExtremities) {
  OOC_SHARED_MESH(path, "horse.ply");
  expect_thin_part_seeds_reach(path, 72.0, 78.0);
}

// Laurana's ear, which regions wrap around and base triangles fold over (their corners' normals turned
// by 120 degrees and more): without fidelity rounds the remesh comes from 71.3 dB to 79.2 with seeds in
// thin parts (78.7 with the wrap test alone), at the same vertex count within 3%.
TEST(Remesh, SeedsInThinPartsReachLauranasEar) {
  OOC_SHARED_MESH(path, "laurana_50k.ply");
  expect_thin_part_seeds_reach(path, 73.0, 77.0);
}

// Three consecutive samples of a seam made a base triangle (an "ear") in both patches of the seam, and
// the welded model had a pillow: two triangles over the same three vertices and an edge with four
// triangles. This sphere (50k faces, seed 10, patches of 2048 faces) had one before ears were flipped;
// since seams are sampled by their smoothed length, ears are rarer (seed 10 has none) and seed 3 has one.
TEST(Remesh, EarsOnBothSidesOfASeamDoNotWeldIntoAPillow) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 50000;
  so.seed = 3;
  const std::string path = dir.file("sphere-3.ply");
  write_synthetic_ply(path, so, false);
  const auto part = partition_of(path, dir, 2048);
  const ModelRemesh model = codec::remesh_model(*part, codec::ModelRemeshOptions{});
  uint64_t flipped = 0;
  for (const auto& p : model.patches) flipped += p.result.ears_flipped;
  EXPECT_GT(flipped, 0u);
  for (int k : {0, 4}) {
    const TriangleMesh welded = codec::weld_level(model, k);
    const MeshStatistics s = compute_mesh_statistics(welded);
    EXPECT_EQ(s.non_manifold_edges, 0u) << "level " << k;
    EXPECT_EQ(s.boundary_edges, 0u) << "level " << k;
    std::set<std::array<uint32_t, 3>> sorted;
    for (Triangle t : welded.triangles) {
      std::sort(t.begin(), t.end());
      EXPECT_TRUE(sorted.insert(t).second) << "two triangles over the same vertices at level " << k;
    }
  }
}

// Two seam vertices of one patch at one position (a seam piece shorter than the lattice step, decoded)
// weld into one vertex; the triangle between them and an inner vertex has a repeated vertex and goes.
TEST(Remesh, TheWeldDropsTrianglesThatItsSeamVerticesCollapse) {
  codec::SemiRegularMesh a;
  a.positions = {{0, 0, 0}, {1, 0, 0}, {1, 0, 0}, {2, 0, 0}, {1, 1, 0}};  // 1 and 2: one point
  a.curve = {0, 0, 0, 0, -1};
  a.level_end = {5};
  a.faces = {{{0, 1, 4}, {1, 2, 4}, {2, 3, 4}}};
  codec::SemiRegularMesh b = a;  // the patch across the seam, its inner vertex mirrored
  b.positions[4].y = -1;
  b.faces = {{{0, 4, 1}, {1, 4, 2}, {2, 4, 3}}};
  uint64_t dropped = 0;
  const TriangleMesh welded = codec::weld_meshes({&a, &b}, {0, 0}, &dropped);
  EXPECT_EQ(dropped, 2u);
  EXPECT_EQ(welded.positions.size(), 5u);  // three seam vertices, two inner ones
  ASSERT_EQ(welded.triangles.size(), 4u);
  const MeshStatistics s = compute_mesh_statistics(welded);
  EXPECT_EQ(s.non_manifold_edges, 0u);
  EXPECT_EQ(s.boundary_edges, 4u);
}

// --vertex-ratio: the finest level has about that many times the input's vertices.
TEST(Remesh, TheVertexRatioSetsTheFinestLevelsSize) {
  ScratchDir dir;
  const std::string path = synthetic_sphere(dir, 30000);
  const auto part = partition_of(path, dir, 8192);
  const double input = static_cast<double>(part->stats().input_vertices);
  for (double ratio : {1.0, 3.5}) {
    codec::ModelRemeshOptions o;
    o.levels = 3;
    o.vertex_ratio = ratio;
    const ModelRemesh model = codec::remesh_model(*part, o);
    const double got = static_cast<double>(codec::weld_level(model, 3).positions.size()) / input;
    EXPECT_GT(got, 0.8 * ratio) << ratio;
    EXPECT_LT(got, 1.25 * ratio) << ratio;
  }
  // With one level the ratio's base would be 0.6 x the input's vertices: capped at a quarter (a base is
  // a simplification; with about as many seeds as vertices Lloyd settles nothing and took 14 x as long).
  codec::ModelRemeshOptions one;
  one.levels = 1;
  const ModelRemesh model = codec::remesh_model(*part, one);
  const double base = static_cast<double>(codec::weld_level(model, 0).positions.size()) / input;
  EXPECT_GT(base, 0.8 * codec::kMostBaseVertexShare);
  EXPECT_LT(base, 1.25 * codec::kMostBaseVertexShare);
}

// --levels auto: five levels where a five-level base mesh is small against the model (edges at most 2%
// of the diagonal) and keeps a few dozen vertices per patch; else four. Numbers of real models: the
// 20M-face synthetic sphere (384 patches, area ~15, diagonal 3.7), the bunny, a billion faces.
TEST(Remesh, AutomaticLevelsCoarsenTheBaseOfLargeModelsOnly) {
  codec::LevelsInput sphere;
  sphere.input_vertices = 1e7;
  sphere.area = 15;
  sphere.diagonal = 3.7;
  sphere.patches = 384;
  EXPECT_EQ(codec::automatic_levels(sphere), 5);
  codec::LevelsInput billion = sphere;
  billion.input_vertices = 5e8;
  billion.patches = 19200;  // 26k input vertices per patch, as at 20M: six levels would leave 16 base vertices per patch
  EXPECT_EQ(codec::automatic_levels(billion), 5);
  codec::LevelsInput small_patches = sphere;
  small_patches.patches = 1000;  // 24 base vertices per patch at five levels
  EXPECT_EQ(codec::automatic_levels(small_patches), 4);
  codec::LevelsInput bunny;
  bunny.input_vertices = 34834;
  bunny.area = 0.0573;
  bunny.diagonal = 0.250;
  bunny.patches = 1;  // even in one patch: its five-level base edge is 11% of the diagonal
  EXPECT_EQ(codec::automatic_levels(bunny), 4);
  // The edge rule's threshold: the same model a little smaller and a little larger than where a
  // five-level base edge is exactly 2% of the diagonal.
  const double edge5 = std::sqrt(2.0 * sphere.area / (std::sqrt(3.0) * sphere.vertex_ratio * sphere.input_vertices / 1024.0));
  codec::LevelsInput near = sphere;
  near.diagonal = edge5 / codec::kAutomaticEdgeShare * 1.01;
  EXPECT_EQ(codec::automatic_levels(near), 5);
  near.diagonal = edge5 / codec::kAutomaticEdgeShare * 0.99;
  EXPECT_EQ(codec::automatic_levels(near), 4);
  codec::LevelsInput explicit_base = sphere;
  explicit_base.base_vertices = 5000;
  EXPECT_EQ(codec::automatic_levels(explicit_base), 4);
  codec::LevelsInput empty;
  EXPECT_EQ(codec::automatic_levels(empty), 4);

  // From a partition: its area, box and patch count. 600k faces: four levels with the default ratio
  // (a five-level base edge of 4% of the diagonal), five with --vertex-ratio 16 (1.7%).
  ScratchDir dir;
  const std::string path = synthetic_sphere(dir, 600000);
  const auto part = partition_of(path, dir, 65536);
  codec::ModelRemeshOptions o;
  EXPECT_EQ(codec::automatic_levels(*part, o), 4);
  o.vertex_ratio = 16;
  EXPECT_EQ(codec::automatic_levels(*part, o), 5);

  // From the input up: five levels partition again with four times the patch faces, unless the
  // patch size was given; four levels keep the first partition.
  std::vector<uint32_t> asked;
  auto partition_with = [&](uint32_t faces) {
    asked.push_back(faces);
    return partition_of(path, dir, faces);
  };
  codec::ChosenPartition chosen = codec::partition_for_levels(partition_with, -1, 65536, true, o);
  EXPECT_EQ(chosen.levels, 5);
  EXPECT_EQ(chosen.patch_faces, 262144u);
  EXPECT_EQ(asked, (std::vector<uint32_t>{65536, 262144}));
  EXPECT_LT(chosen.part->patches().size(), part->patches().size());
  asked.clear();
  chosen = codec::partition_for_levels(partition_with, -1, 65536, false, o);
  EXPECT_EQ(chosen.levels, 5);
  EXPECT_EQ(asked, (std::vector<uint32_t>{65536}));
  // A memory budget that does not hold the larger patches keeps the first size.
  asked.clear();
  auto within_budget = [&](uint32_t faces) {
    asked.push_back(faces);
    if (faces > 65536) fail(ErrorKind::resource, "--memory is too small for this input");
    return partition_of(path, dir, faces);
  };
  chosen = codec::partition_for_levels(within_budget, -1, 65536, true, o);
  EXPECT_EQ(chosen.levels, 5);
  EXPECT_EQ(chosen.patch_faces, 65536u);
  EXPECT_EQ(asked, (std::vector<uint32_t>{65536, 262144, 65536}));
  EXPECT_EQ(chosen.part->patches().size(), part->patches().size());
  asked.clear();
  chosen = codec::partition_for_levels(partition_with, -1, 65536, true, codec::ModelRemeshOptions{});
  EXPECT_EQ(chosen.levels, 4);
  EXPECT_EQ(asked, (std::vector<uint32_t>{65536}));
  // Asked levels are kept as they are, from one partition, even where auto would take five.
  asked.clear();
  chosen = codec::partition_for_levels(partition_with, 3, 65536, true, o);
  EXPECT_EQ(chosen.levels, 3);
  EXPECT_EQ(chosen.patch_faces, 65536u);
  EXPECT_EQ(asked, (std::vector<uint32_t>{65536}));
}

}  // namespace
}  // namespace ooc::test

namespace ooc::test {
namespace {

// Feature snapping (RemeshOptions::snap_distance) on a height field of sharp ridges (a triangle wave,
// crests one input edge wide), which the relaxed triangles cut across: with it, the input's vertices
// come much nearer the remeshed surface, every moved vertex sits on an input vertex, no triangle turns
// over against the unsnapped mesh, and the seams still agree.
TEST(Remesh, FeatureSnappingBringsTheCrestsOfRidgesBack) {
  ScratchDir dir;
  TriangleMesh ridges;
  const int n = 120;
  auto at = [&](int i, int j) { return static_cast<uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const int phase = i % 20;  // crests at i = 10, 30, ...: slopes of 0.15 per input edge (56 degrees)
      ridges.positions.push_back({float(i) * 0.1f, float(j) * 0.1f, 0.15f * float(phase <= 10 ? phase : 20 - phase)});
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      ridges.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      ridges.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  write_ply(dir.file("ridges.ply"), ridges);
  const auto part = partition_of(dir.file("ridges.ply"), dir, 8000);
  codec::ModelRemeshOptions o;
  o.levels = 3;
  o.snap_distance = 0;
  o.surface_fit = false;    // it would move the snapped vertices off their input vertices afterwards
  o.relax_snapped = false;  // the snap alone: every vertex it moves sits on an input vertex (the next test relaxes)
  const ModelRemesh plain = codec::remesh_model(*part, o);
  o.snap_distance = codec::ModelRemeshOptions{}.snap_distance;
  const ModelRemesh snapped = codec::remesh_model(*part, o);
  expect_seams_agree(*part, snapped, o.levels);
  // Distances of the input's vertices to each remeshed surface.
  auto distances = [&](const ModelRemesh& model) {
    const TriangleBvh bvh(codec::weld_level(model, o.levels));
    double sum = 0, most = 0;
    for (const Vec3f& p : ridges.positions) {
      const double d2 = bvh.closest(Vec3d(p)).distance2;
      sum += d2;
      most = std::max(most, d2);
    }
    return std::make_pair(std::sqrt(sum / double(ridges.positions.size())), std::sqrt(most));
  };
  const auto [plain_rms, plain_max] = distances(plain);
  const auto [snapped_rms, snapped_max] = distances(snapped);
  EXPECT_LT(snapped_rms, 0.6 * plain_rms) << plain_rms << " -> " << snapped_rms;
  EXPECT_LE(snapped_max, plain_max);
  std::set<std::array<float, 3>> input_vertices;
  for (const Vec3f& p : ridges.positions) input_vertices.insert({p.x, p.y, p.z});
  uint64_t moved = 0;
  ASSERT_EQ(plain.patches.size(), snapped.patches.size());
  for (size_t k = 0; k < plain.patches.size(); ++k) {
    const codec::SemiRegularMesh& a = plain.patches[k].result.mesh;
    const codec::SemiRegularMesh& b = snapped.patches[k].result.mesh;
    ASSERT_EQ(a.positions.size(), b.positions.size());
    ASSERT_EQ(a.faces.back(), b.faces.back());  // the connectivity does not change
    uint32_t here = 0;
    for (size_t v = 0; v < a.positions.size(); ++v) {
      if (a.positions[v] == b.positions[v]) continue;
      ++here;
      EXPECT_LT(a.curve[v], 0) << "a boundary vertex moved";
      EXPECT_TRUE(input_vertices.count({b.positions[v].x, b.positions[v].y, b.positions[v].z})) << "vertex " << v;
    }
    EXPECT_EQ(here, snapped.patches[k].result.snapped);
    moved += here;
    for (const Triangle& t : b.faces.back()) {
      auto normal = [&](const codec::SemiRegularMesh& m) {
        const Vec3d p0(m.positions[t[0]]), p1(m.positions[t[1]]), p2(m.positions[t[2]]);
        return cross(p1 - p0, p2 - p0);
      };
      EXPECT_GT(dot(normal(a), normal(b)), 0.0) << "a triangle turned over";
    }
  }
  EXPECT_GT(moved, 100u);
}

// A snap onto a tip stretches the snapped vertex's triangles into spikes that stand off the surface
// (the horse's ears); relaxing the free corners of those triangles afterwards, the snapped vertices
// fixed, shares the stretch: the remesh comes nearer the input both ways, the snapped vertices stay on
// their input vertices, no relaxed vertex moves more than two finest edges, none on a seam.
TEST(Remesh, RelaxingAroundSnappedVerticesRemovesSpikes) {
  OOC_SHARED_MESH(path, "horse.ply");
  ScratchDir dir;
  const auto part = partition_of(path, dir, 65536);
  codec::ModelRemeshOptions o;
  o.levels = 4;
  o.surface_fit = false;  // it moves snapped vertices off their input vertices afterwards
  // The ears' spikes come from a base whose regions wrap around the ears; split, they leave few
  // spikes to relax (the relaxation then changes the horse's RMS by under 1%).
  o.thin_part_rounds = 0;
  o.relax_snapped = false;
  const ModelRemesh spiky = codec::remesh_model(*part, o);
  o.relax_snapped = true;
  const ModelRemesh relaxed = codec::remesh_model(*part, o);
  // Snapping is the last step before the relaxation: without it, the snapped vertices alone differ.
  o.snap_distance = 0;
  const ModelRemesh unsnapped = codec::remesh_model(*part, o);
  ASSERT_EQ(spiky.patches.size(), relaxed.patches.size());
  ASSERT_EQ(spiky.patches.size(), unsnapped.patches.size());
  const TriangleMesh input = load_mesh(path);
  std::set<std::array<float, 3>> input_vertices;
  for (const Vec3f& p : input.positions) input_vertices.insert({p.x, p.y, p.z});
  const double finest_edge = relaxed.summary.base_edge / 16;
  uint64_t moved = 0;
  for (size_t k = 0; k < relaxed.patches.size(); ++k) {
    const codec::SemiRegularMesh& a = spiky.patches[k].result.mesh;
    const codec::SemiRegularMesh& b = relaxed.patches[k].result.mesh;
    const codec::SemiRegularMesh& before_snap = unsnapped.patches[k].result.mesh;
    ASSERT_EQ(a.positions.size(), b.positions.size());
    ASSERT_EQ(a.positions.size(), before_snap.positions.size());
    EXPECT_EQ(spiky.patches[k].result.snapped, relaxed.patches[k].result.snapped);
    uint32_t here = 0, snapped = 0;
    for (size_t v = 0; v < a.positions.size(); ++v) {
      const bool was_snapped = a.positions[v] != before_snap.positions[v];
      if (was_snapped) {
        ++snapped;
        EXPECT_TRUE(input_vertices.count({a.positions[v].x, a.positions[v].y, a.positions[v].z})) << "vertex " << v << " snapped off the input's vertices";
        EXPECT_EQ(a.positions[v], b.positions[v]) << "vertex " << v << " left the input vertex it was snapped onto";
      }
      if (a.positions[v] == b.positions[v]) continue;
      ++here;
      EXPECT_LT(b.curve[v], 0) << "a boundary vertex moved";
      EXPECT_GE(v, b.level_end[0]) << "a base vertex moved";
      EXPECT_LE(length(Vec3d(a.positions[v]) - Vec3d(b.positions[v])), 2 * finest_edge * (1 + 1e-6)) << "vertex " << v;
    }
    EXPECT_EQ(snapped, spiky.patches[k].result.snapped);
    EXPECT_EQ(here, relaxed.patches[k].result.snap_relaxed);
    moved += here;
  }
  EXPECT_GT(moved, 100u);
  CompareOptions co;
  co.samples = 300000;
  const DistanceReport before = compare_meshes(input, codec::weld_level(spiky, 4), co);
  const DistanceReport after = compare_meshes(input, codec::weld_level(relaxed, 4), co);
  EXPECT_LT(after.rms_ba, 0.95 * before.rms_ba) << before.rms_ba << " -> " << after.rms_ba;
  EXPECT_LT(after.rms_sym, before.rms_sym);
  // An absolute floor under this remesh's (82.1 -> 82.6 dB): thin parts make a remesh's PSNR vary by a
  // dB or two with the rounding of its projections (BENCHMARKS.md), so the gains above are the test.
  EXPECT_GT(after.psnr_rms, 81.5) << before.psnr_rms;
}

}  // namespace
}  // namespace ooc::test

namespace ooc::test {
namespace {

// Every public mesh remeshes with the defaults without a patch falling back to its input triangles
// (whose levels would then refine the input itself: 4^L times its faces) and without a finest edge six
// finest edges long (a triangle bridging a thin part: horse's legs did when its seam was sampled more
// sparsely, 4.5 dB of remeshing error from a dozen triangles). A seed that Lloyd cannot move because its
// region is empty (its foot's vertices all belong to other regions) used to fail every repair round of
// horse's second patch then.
TEST(Remesh, NoPublicMeshFallsBackOrBridgesAThinPart) {
  for (const char* name : {"bunny.ply", "armadillo_86k.ply", "horse.ply", "igea.ply", "laurana_50k.ply"}) {
    OOC_SHARED_MESH(path, name);
    ScratchDir dir;
    const auto part = partition_of(path, dir, 65536);
    codec::ModelRemeshOptions o;
    o.levels = 4;
    // The remesher's own bridges: snapping a vertex onto a tip (a claw's) stretches its edges on purpose.
    o.snap_distance = 0;
    o.surface_fit = false;
    const ModelRemesh model = codec::remesh_model(*part, o);
    const double finest_edge = model.summary.base_edge / 16;
    size_t finest = 0, stretched = 0;
    for (const auto& p : model.patches) {
      EXPECT_FALSE(p.result.fallback) << name << ": " << p.result.fallback_reason;
      const auto& m = p.result.mesh;
      finest += m.positions.size();
      for (const Triangle& t : m.faces.back())
        for (int k = 0; k < 3; ++k)
          stretched += length(Vec3d(m.positions[t[k]]) - Vec3d(m.positions[t[(k + 1) % 3]])) > 6 * finest_edge;
    }
    EXPECT_LT(finest, 4 * part->stats().input_vertices) << name;
    EXPECT_EQ(stretched, 0u) << name;
  }
}

// Patches only a couple of base edges wide (a terrain cut into 512-face patches: the base edge is the
// model's) leave interior seeds whose regions border one or two others, which no added seed repairs;
// before the repair dropped them, one such patch fell back to its input triangles (and at 20M faces
// with 32768-face patches two did, their input refined to 2 x 8.4M finest triangles).
TEST(Remesh, NarrowPatchesGetABaseMesh) {
  ScratchDir dir;
  const RemeshedTerrain t = remesh_terrain(dir, 100000, 512, 4);
  ASSERT_GT(t.model.patches.size(), 200u);
  EXPECT_EQ(t.model.summary.fallbacks, 0u);
  for (const auto& p : t.model.patches) EXPECT_FALSE(p.result.fallback) << p.result.fallback_reason;
  expect_seams_agree(*t.part, t.model, 4);
}

// Next to a fallback the seams are raw, and an input triangle with two edges on a seam is an ear: the
// neighbour's base may have an ear on the same two edges, and welded the two closed into a pillow (this
// terrain in 512-face patches: Euler characteristic 2 and a non-manifold edge, before the fallback's ears
// were flipped).
TEST(Remesh, AFallbackNextToARawSeamDoesNotWeldIntoAPillow) {
  ScratchDir dir;
  const RemeshedTerrain t = remesh_terrain(dir, 400000, 512, 4);
  ASSERT_GE(t.model.summary.fallbacks, 1u) << "no patch falls back here any more: find another case for this test";
  const MeshStatistics in = compute_mesh_statistics(t.path);
  expect_welded_like_input(t.model, in, 0);
  EXPECT_EQ(compute_mesh_statistics(codec::weld_level(t.model, 0)).non_manifold_edges, 0u);
}

// Eight spheres of 128 faces (an octahedron split twice), radius 0.2 to 0.375, 3 apart.
constexpr int kBeads = 8;
TriangleMesh beads_mesh() {
  TriangleMesh sphere;  // an octahedron split twice, on the unit sphere
  sphere.positions = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  sphere.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int split = 0; split < 2; ++split) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> middle;
    auto mid = [&](uint32_t a, uint32_t b) {
      const auto [it, added] = middle.emplace(std::minmax(a, b), static_cast<uint32_t>(sphere.positions.size()));
      if (added) sphere.positions.push_back(Vec3f(normalized(Vec3d(sphere.positions[a]) + Vec3d(sphere.positions[b]))));
      return it->second;
    };
    std::vector<Triangle> finer;
    for (const Triangle& t : sphere.triangles) {
      const uint32_t ab = mid(t[0], t[1]), bc = mid(t[1], t[2]), ca = mid(t[2], t[0]);
      finer.insert(finer.end(), {{t[0], ab, ca}, {ab, t[1], bc}, {ca, bc, t[2]}, {ab, bc, ca}});
    }
    sphere.triangles = std::move(finer);
  }
  TriangleMesh beads;
  for (int i = 0; i < kBeads; ++i) {
    const Vec3f centre{3.0f * float(i % 2), 3.0f * float((i / 2) % 2), 3.0f * float(i / 4)};
    const float radius = 0.2f + 0.025f * float(i);
    const auto first = static_cast<uint32_t>(beads.positions.size());
    for (const Vec3f& p : sphere.positions) beads.positions.push_back(centre + p * radius);
    for (const Triangle& t : sphere.triangles) beads.triangles.push_back({first + t[0], first + t[1], first + t[2]});
  }
  return beads;
}

// Beads: closed components far smaller than a base triangle (a sphere of 128 faces, a fifth of the base
// edge across), many in one patch. Farthest-point sampling gives each one seed or none; before every
// closed component started with six, the repairs dropped the lone seeds as islands, the patch fell back
// to its input decimated to flat tetrahedra (34 dB at level 4), and once no seed was left they crashed.
TEST(Remesh, EveryBeadOfAPatchGetsABaseOfItsOwn) {
  ScratchDir dir;
  const TriangleMesh beads = beads_mesh();
  write_ply(dir.file("beads.ply"), beads);
  const auto part = partition_of(dir.file("beads.ply"), dir, 65536);
  ASSERT_EQ(part->patches().size(), 1u);
  codec::ModelRemeshOptions o;
  o.levels = 4;
  const ModelRemesh model = codec::remesh_model(*part, o);
  EXPECT_EQ(model.summary.fallbacks, 0u);
  EXPECT_GT(model.summary.base_edge, 2 * 0.375);  // the beads are smaller than a base triangle
  EXPECT_EQ(model.patches[0].result.mesh.level_end[0], uint32_t{6 * kBeads});
  const MeshStatistics in = compute_mesh_statistics(dir.file("beads.ply"));
  for (int k = 0; k <= o.levels; ++k) expect_welded_like_input(model, in, k);
  // Every bead there, on its sphere: within 5% of the smallest bead's radius of the input (its facets' creases;
  // the fallback's tetrahedra were 0.42 off).
  const DistanceReport d = compare_meshes(beads, codec::weld_level(model, o.levels));
  EXPECT_LT(d.hausdorff_sym, 0.05 * 0.2) << d.hausdorff_ab << " " << d.hausdorff_ba;
}

// A fallback's decimation keeps six vertices of every component (with the patch's target it made each
// bead a flat tetrahedron, whose levels folded onto one side of the sphere).
TEST(Remesh, TheFallbacksDecimationKeepsEveryBeadRound) {
  const TriangleMesh beads = beads_mesh();
  const auto coarse = codec::decimate_keeping(beads.positions, beads.triangles, std::vector<uint8_t>(beads.positions.size(), 0), 4);
  ASSERT_TRUE(coarse.has_value());
  const size_t per_bead = beads.positions.size() / kBeads;
  std::vector<std::set<uint32_t>> kept(kBeads);
  for (const Triangle& t : *coarse)
    for (uint32_t v : t) kept[v / per_bead].insert(v);
  for (int i = 0; i < kBeads; ++i) EXPECT_EQ(kept[static_cast<size_t>(i)].size(), 6u) << "bead " << i;
  EXPECT_EQ(coarse->size(), size_t{8 * kBeads});  // an octahedron each: closed, 8 triangles
}

// A patch that still gets no base keeps its input triangles coarsened by edge collapses (its boundary
// kept whole), not the input itself, which its levels would refine to 4^L times its triangles. Patches of
// 256 faces (2-3 base vertices inside each) still leave one such patch in this terrain.
TEST(Remesh, AFallbackBaseIsTheInputCoarsenedWithItsBoundaryKept) {
  ScratchDir dir;
  const int levels = 3;
  const RemeshedTerrain t = remesh_terrain(dir, 100000, 256, levels);
  ASSERT_GE(t.model.summary.fallbacks, 1u) << "no patch falls back here any more: find another case for this test";
  for (size_t i = 0; i < t.model.patches.size(); ++i) {
    const codec::RemeshResult& r = t.model.patches[i].result;
    if (!r.fallback) continue;
    const uint32_t input_vertices = t.part->patches()[i].vertices, boundary_edges = t.part->patches()[i].boundary_edges;
    const uint32_t base = r.mesh.level_end[0];
    EXPECT_LT(base, input_vertices * 3 / 4) << "patch " << i;
    EXPECT_GE(base, boundary_edges) << "patch " << i;  // every boundary vertex kept
  }
  expect_seams_agree(*t.part, t.model, levels);
  const MeshStatistics in = compute_mesh_statistics(t.path);
  for (int k = 0; k <= levels; ++k) expect_welded_like_input(t.model, in, k);
}

}  // namespace
}  // namespace ooc::test

namespace ooc::test {
namespace {

// A seam is a chain of input edges zigzagging across the surface; its base segments follow the length
// of its shape, not of the zigzag, so that its vertices are spaced like the interior's.
TEST(BoundaryCurve, BaseSegmentsFollowTheSmoothedLengthNotTheZigzag) {
  codec::BoundaryCurve zigzag;
  for (int i = 0; i <= 100; ++i) zigzag.points.push_back({0.01 * i, i % 2 ? 0.005 : -0.005, 0});
  zigzag.measure();
  EXPECT_NEAR(zigzag.total(), 100 * std::sqrt(0.01 * 0.01 + 0.01 * 0.01), 1e-9);  // 1.41
  EXPECT_NEAR(zigzag.smoothed_length(), 1.0, 0.01);                              // the line it follows
  const std::vector<double> params = zigzag.base_params(0.1);
  EXPECT_EQ(params.size(), 11u);  // 10 segments of the 1.0 line, not 14 of the 1.41 polyline
  EXPECT_EQ(params.front(), 0.0);
  EXPECT_EQ(params.back(), zigzag.total());
  // A straight polyline is its own smoothed polyline.
  codec::BoundaryCurve straight;
  for (int i = 0; i <= 10; ++i) straight.points.push_back({0.1 * i, 0, 0});
  straight.measure();
  EXPECT_NEAR(straight.smoothed_length(), straight.total(), 1e-12);
}

}  // namespace
}  // namespace ooc::test
