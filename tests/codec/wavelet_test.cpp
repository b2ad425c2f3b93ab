// The butterfly lifting wavelet: exact reconstruction, energy in the normal component, seams that
// both patches code and reconstruct identically.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <tuple>

#include "codec/model_remesh.h"
#include "codec/subdivision.h"
#include "codec/wavelet.h"
#include "tests/partition_support.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

codec::ModelRemesh remesh(const std::string& path, const ScratchDir& dir, uint32_t patch_faces, int levels, double adaptive = 0) {
  static std::unique_ptr<partition::Partition> keep;  // the model refers to patches only by value
  keep = partition_of(path, dir, patch_faces);
  codec::ModelRemeshOptions mo;
  mo.levels = levels;
  mo.adaptive = adaptive;
  return codec::remesh_model(*keep, mo);
}

std::vector<Vec3d> positions_of(const codec::SemiRegularMesh& m) {
  std::vector<Vec3d> x;
  for (const Vec3f& p : m.positions) x.push_back(Vec3d(p));
  return x;
}

class WaveletShared : public ::testing::TestWithParam<std::string> {};

TEST_P(WaveletShared, ForwardThenInverseReconstructs) {
  OOC_SHARED_MESH(path, GetParam());
  ScratchDir dir;
  for (double adaptive : {0.0, 1e-7}) {
    const auto model = remesh(path, dir, 30000, 4, adaptive);
    Box3 box;
    for (const auto& p : model.patches)
      for (const Vec3f& q : p.result.mesh.positions) box.add(q);
    for (const auto& p : model.patches) {
      const auto& m = p.result.mesh;
      for (double update : {0.0, 0.125}) {
        const codec::ButterflyWavelet w(m, update);
        const auto x = positions_of(m);
        const auto c = w.forward(x);
        const auto y = w.inverse(c, w.levels());
        ASSERT_EQ(y.size(), x.size());
        double worst = 0;
        for (size_t i = 0; i < x.size(); ++i) worst = std::max(worst, length(x[i] - y[i]));
        EXPECT_LE(worst, 1e-6 * box.diagonal()) << "adaptive " << adaptive << " update " << update;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Readme, WaveletShared, ::testing::ValuesIn(shared_mesh_names()),
                         [](const auto& param_info) { return param_info.param.substr(0, param_info.param.find('.')); });

// The regular 8-point butterfly reproduces cubic polynomials on a regular grid: over a plane
// subdivided at edge midpoints, a cubic height field's details vanish at every vertex whose stencil
// is the full butterfly (the 3/8-3/8-1/8-1/8 rule that 2.x containers used by mistake, its wings
// taken from the edge's own triangles, misses even a quadratic).
TEST(Wavelet, TheButterflyReproducesCubicsOnARegularGrid) {
  // A hexagon of six triangles around vertex 0, subdivided three times: the interior becomes a
  // regular grid in (u, v) with valence-6 vertices away from the rim and the centre.
  codec::BaseTopology base;
  base.vertices = 7;
  for (uint32_t i = 0; i < 6; ++i) base.triangles.push_back({0, 1 + i, 1 + (i + 1) % 6});
  base.corner.assign(7, 0);
  base.curve_edges.clear();
  for (uint32_t i = 0; i < 6; ++i) base.curve_edges.push_back({codec::edge_key(1 + i, 1 + (i + 1) % 6), 0});
  std::sort(base.curve_edges.begin(), base.curve_edges.end());
  const codec::SemiRegularMesh mesh = codec::subdivide(base, 3);
  std::vector<std::array<double, 2>> uv(mesh.parents.size());
  uv[0] = {0, 0};
  for (uint32_t i = 0; i < 6; ++i) uv[1 + i] = {std::cos(i * 3.14159265358979323846 / 3), std::sin(i * 3.14159265358979323846 / 3)};
  for (uint32_t v = 7; v < mesh.parents.size(); ++v)
    for (int c = 0; c < 2; ++c) uv[v][c] = 0.5 * (uv[mesh.parents[v][0]][c] + uv[mesh.parents[v][1]][c]);
  std::vector<Vec3d> x(uv.size());
  for (size_t v = 0; v < uv.size(); ++v) {
    const double u = uv[v][0], w = uv[v][1];
    x[v] = {u, w, 0.3 * u * u * u - 0.7 * u * w * w + 0.5 * u * u - 0.25 * u * w + 0.1 * w};
  }
  codec::ButterflyWavelet tables(mesh);
  const auto levels = tables.release_tables();
  const codec::ButterflyWavelet wavelet(mesh, 0.0);  // no update: the finest details are predictions' errors
  const codec::WaveletCoefficients c = wavelet.forward(x);
  const auto& finest = levels.back();
  size_t full = 0;
  for (size_t i = 0; i < finest.odd.size(); ++i) {
    if (finest.odd[i].count != 8) continue;
    ++full;
    const Vec3d d = c.details.back()[i];
    EXPECT_LT(length(d), 1e-12) << "vertex " << finest.odd[i].vertex;
  }
  EXPECT_GT(full, 50u) << "the grid has full butterfly stencils to check";
}

TEST(Wavelet, DetailsAreSmallAndShrinkFromLevelToLevel) {
  OOC_SHARED_MESH(path, "horse.ply");
  ScratchDir dir;
  const auto model = remesh(path, dir, 65536, 4);
  // Mean squared detail per level: each level's details are smaller than the previous level's (the
  // surface is smooth at the scale of the coarse levels), and all are tiny against the extent.
  std::vector<double> energy(4, 0.0), count(4, 0.0);
  Box3 box;
  for (const auto& p : model.patches) {
    const auto& m = p.result.mesh;
    for (const Vec3f& q : m.positions) box.add(q);
    const codec::ButterflyWavelet w(m);
    const auto c = w.forward(positions_of(m));
    for (size_t k = 0; k < c.details.size(); ++k)
      for (const Vec3d& d : c.details[k]) {
        energy[k] += squared_length(d);
        count[k] += 1;
      }
  }
  for (size_t k = 0; k < 4; ++k) energy[k] /= count[k];
  for (size_t k = 1; k < 4; ++k) EXPECT_LT(energy[k], energy[k - 1]) << "level " << k + 1;
  EXPECT_LT(std::sqrt(energy[3]), 1e-3 * box.diagonal());
}

TEST(Wavelet, SeamCoefficientsAndReconstructionsAgreeOnBothSides) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const auto model = remesh(path, dir, 12000, 4);
  // For every curve vertex: (seam, param) -> coefficient and reconstruction, from each side.
  std::map<std::pair<uint32_t, double>, std::pair<Vec3d, Vec3d>> seen;
  size_t compared = 0;
  for (const auto& p : model.patches) {
    const auto& m = p.result.mesh;
    const codec::ButterflyWavelet w(m);
    const auto c = w.forward(positions_of(m));
    const auto y = w.inverse(c, w.levels());
    for (int k = 1; k <= w.levels(); ++k)
      for (uint32_t v = m.level_end[static_cast<size_t>(k - 1)]; v < m.level_end[static_cast<size_t>(k)]; ++v) {
        if (m.curve[v] < 0) continue;
        const uint32_t seam = p.seam_of_curve[static_cast<size_t>(m.curve[v])];
        if (seam == UINT32_MAX) continue;
        const Vec3d coef = c.details[static_cast<size_t>(k - 1)][v - m.level_end[static_cast<size_t>(k - 1)]];
        auto [it, fresh] = seen.emplace(std::make_pair(seam, m.param[v]), std::make_pair(coef, y[v]));
        if (!fresh) {
          // The two sides may see the chord reversed: the frame's first two axes flip, exactly.
          const Vec3d& other = it->second.first;
          const Vec3d flipped{-coef.x, -coef.y, coef.z};
          EXPECT_TRUE(std::memcmp(&other, &coef, sizeof coef) == 0 || std::memcmp(&other, &flipped, sizeof coef) == 0)
              << "seam " << seam;
          EXPECT_EQ(0, std::memcmp(&it->second.second, &y[v], sizeof(Vec3d))) << "seam " << seam;
          ++compared;
        }
      }
  }
  EXPECT_GT(compared, 500u);
}

// The stencils of the closed form (the default) and those read off the 1:4 split are the tables the
// vertex fans give, field for field, on every kind of level: closed and open, with seams (curves and
// corners), extraordinary vertices, and on meshes the faster ways cannot read (an edge of three
// triangles, a bow-tie vertex, a flipped triangle), where they fall back for the levels they refuse.
struct Served {
  int carried = 0;  // levels the closed form served
  int split = 0;    // levels from_split served
};
void expect_same_tables(const codec::ButterflyWavelet::Level& x, const codec::ButterflyWavelet::Level& y, const std::string& what) {
  EXPECT_EQ(x.odd.size(), y.odd.size()) << what;
  for (size_t i = 0; i < std::min(x.odd.size(), y.odd.size()); ++i) {
    const auto& p = x.odd[i];
    const auto& q = y.odd[i];
    EXPECT_TRUE(p.vertex == q.vertex && p.first == q.first && p.count == q.count && p.weights == q.weights && p.curve == q.curve &&
                p.a == q.a && p.b == q.b && p.c == q.c && p.d == q.d)
        << what << " vertex " << p.vertex;
  }
  EXPECT_EQ(x.term_vertex, y.term_vertex) << what;
  EXPECT_EQ(x.weights, y.weights) << what;
  EXPECT_EQ(x.update_vertex, y.update_vertex) << what;
  EXPECT_EQ(x.update_weight, y.update_weight) << what;
  EXPECT_EQ(x.update_begin, y.update_begin) << what;
  EXPECT_EQ(x.update_odd, y.update_odd) << what;
}
// of_subdivide: m is subdivide()'s output, so the decoders' construction (the layout taken as given)
// must serve the same levels with the same tables too.
Served expect_same_stencils(const codec::SemiRegularMesh& m, const std::string& what, bool of_subdivide = false) {
  using Stencils = codec::ButterflyWavelet::Stencils;
  if (of_subdivide) {
    codec::ButterflyWavelet given(m, 0.25, Stencils::closed_form_of_subdivide), checked(m, 0.25, Stencils::closed_form);
    EXPECT_EQ(given.levels_carried(), checked.levels_carried()) << what;
    EXPECT_EQ(given.levels_from_split(), checked.levels_from_split()) << what;
    const auto a = given.release_tables(), b = checked.release_tables();
    EXPECT_EQ(a.size(), b.size()) << what;
    for (size_t k = 0; k < std::min(a.size(), b.size()); ++k)
      expect_same_tables(a[k], b[k], what + " level " + std::to_string(k + 1) + " (closed form, layout given)");
  }
  codec::ButterflyWavelet closed(m, 0.25, Stencils::closed_form);
  codec::ButterflyWavelet split(m, 0.25, Stencils::from_split);
  codec::ButterflyWavelet fans(m, 0.25, Stencils::from_fans);
  EXPECT_EQ(fans.levels_from_split(), 0);
  EXPECT_EQ(split.levels_carried(), 0);
  EXPECT_GE(closed.levels_from_split(), closed.levels_carried());
  const Served served{closed.levels_carried(), split.levels_from_split()};
  const auto a = closed.release_tables(), b = split.release_tables(), c = fans.release_tables();
  EXPECT_EQ(a.size(), c.size()) << what;
  EXPECT_EQ(b.size(), c.size()) << what;
  for (size_t k = 0; k < c.size(); ++k) {
    if (k < a.size()) expect_same_tables(a[k], c[k], what + " level " + std::to_string(k + 1) + " (closed form)");
    if (k < b.size()) expect_same_tables(b[k], c[k], what + " level " + std::to_string(k + 1) + " (split)");
  }
  return served;
}

// Boundary edges on `slots` curve slots in turn; corners where the slot changes.
codec::BaseTopology topology(uint32_t vertices, std::vector<Triangle> triangles, int32_t slots = 3) {
  codec::BaseTopology base;
  base.vertices = vertices;
  base.triangles = std::move(triangles);
  base.corner.assign(vertices, 0);
  int32_t slot = 0;
  for (uint64_t key : codec::boundary_edges(base.triangles)) base.curve_edges.push_back({key, slot++ % slots});
  // Corners: boundary vertices where the slot changes.
  std::map<uint32_t, std::set<int32_t>> slots_at;
  for (const auto& [key, s] : base.curve_edges) {
    slots_at[static_cast<uint32_t>(key >> 32)].insert(s);
    slots_at[static_cast<uint32_t>(key)].insert(s);
  }
  for (const auto& [v, set] : slots_at)
    if (set.size() > 1) base.corner[v] = 1;
  return base;
}

TEST(Wavelet, StencilsFromTheSplitAreTheStencilsFromTheFans) {
  // An octahedron (closed, valence 4 everywhere), the hexagon of the butterfly test (open, one curve),
  // a strip of two hexagons with three curve slots, and meshes the split cannot read or that have odd
  // vertices: three triangles on one edge, a bow-tie (two fans at one vertex), a flipped triangle, a
  // pillow. The last fields: how many levels the closed form and the split serve (kAll: every level).
  constexpr int kAll = 99;
  const std::vector<std::tuple<std::string, codec::BaseTopology, int, int>> bases = {
      {"octahedron", topology(6, {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}}), kAll, kAll},
      {"hexagon", topology(7, {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 5}, {0, 5, 6}, {0, 6, 1}}), kAll, kAll},
      {"strip", topology(10, {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 5}, {0, 5, 6}, {0, 6, 1}, {7, 3, 2}, {7, 4, 3}, {7, 8, 4}, {7, 9, 8}, {7, 2, 9}}),
       kAll, kAll},
      // Two closed fans at vertex 0 (two octahedra's caps glued at their apex): a ring is refused.
      {"closed bow-tie",
       topology(9, {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}, {1, 4, 3}, {1, 3, 2}, {0, 5, 6}, {0, 6, 7}, {0, 7, 8}, {0, 8, 5}, {5, 8, 7}, {5, 7, 6}}),
       kAll, kAll},
      {"three triangles on an edge", topology(5, {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}}), 0, 0},
      {"bow-tie", topology(5, {{0, 1, 2}, {0, 3, 4}}), 0, kAll},
      // One curve through the bow-tie's centre, which is then no corner: it has four curve neighbours.
      {"bow-tie on one curve", topology(5, {{0, 1, 2}, {0, 3, 4}}, 1), 0, kAll},
      {"flipped triangle", topology(4, {{0, 1, 2}, {0, 1, 3}}), 0, kAll},
      // Two triangles on the same three vertices, facing away from each other (subdivide() takes its
      // hashing path): level 1 is served, and it puts four triangles on the edges of its middle ones.
      {"pillow", topology(3, {{0, 1, 2}, {0, 2, 1}}), 1, 1},
  };
  for (const auto& [name, base, carried, split] : bases)
    for (int levels : {1, 2, 4}) {
      const std::string what = name + " at " + std::to_string(levels) + " levels";
      const Served served = expect_same_stencils(codec::subdivide(base, levels), what, true);
      EXPECT_EQ(served.carried, std::min(carried, levels)) << what;
      EXPECT_EQ(served.split, std::min(split, levels)) << what;
    }
}

TEST(Wavelet, StencilsFromTheSplitAreTheStencilsFromTheFansOnRemeshedScans) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  for (double adaptive : {0.0, 1e-7}) {
    const auto model = remesh(path, dir, 12000, 4, adaptive);
    for (size_t i = 0; i < model.patches.size(); ++i) {
      const auto& m = model.patches[i].result.mesh;
      const std::string what = "patch " + std::to_string(i) + (adaptive > 0 ? " (adaptive)" : "");
      // Uniform levels are in the split's layout; adaptive ones (their hierarchy) are not.
      const Served served = expect_same_stencils(m, what);
      EXPECT_EQ(served.carried, adaptive > 0 ? 0 : m.levels) << what;
      EXPECT_EQ(served.split, adaptive > 0 ? 0 : m.levels) << what;
    }
  }
}

}  // namespace
}  // namespace ooc::test
