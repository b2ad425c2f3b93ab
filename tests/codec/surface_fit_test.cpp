// Surface fit (codec/surface_fit.h): the two finest levels' interior vertices moved along their
// prediction normals, by at most half a finest edge, and the mesh nearer the input both ways.
#include <cmath>

#include "codec/model_remesh.h"
#include "codec/wavelet.h"
#include "ooc/surface_distance.h"
#include "partition/partition.h"
#include "tests/partition_support.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

TEST(SurfaceFit, FinestLevelsMoveAlongTheirNormalsAndComeNearerTheInput) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const auto part = partition_of(path, dir, 65536);
  codec::ModelRemeshOptions o;
  o.levels = 4;
  o.surface_fit = false;
  const codec::ModelRemesh on_surface = codec::remesh_model(*part, o);
  o.surface_fit = true;
  const codec::ModelRemesh fitted = codec::remesh_model(*part, o);
  ASSERT_EQ(on_surface.patches.size(), fitted.patches.size());
  const double finest_edge = fitted.summary.base_edge / 16;
  for (size_t p = 0; p < fitted.patches.size(); ++p) {
    const codec::RemeshResult& a = on_surface.patches[p].result;
    const codec::RemeshResult& b = fitted.patches[p].result;
    ASSERT_EQ(a.mesh.faces, b.mesh.faces);
    ASSERT_EQ(a.mesh.positions.size(), b.mesh.positions.size());
    EXPECT_EQ(a.surface_fitted, 0u);
    // The base, the coarser levels and the curves stay; the rest moves along the normals of the
    // predictions (from the unfitted coarser levels) by at most half a finest edge.
    const codec::ButterflyWavelet w(a.mesh);
    const std::vector<Vec3d> x(a.mesh.positions.begin(), a.mesh.positions.end());
    std::vector<uint8_t> checked(x.size(), 0);
    uint32_t movable = 0, moved = 0;
    double longest = 0, tangential = 0;
    for (int k = 3; k <= 4; ++k)
      for (size_t i = 0; i < w.added(k); ++i) {
        const auto pr = w.prediction(k, i, x);
        if (pr.curve) continue;
        checked[pr.vertex] = 1;
        ++movable;
        const Vec3d d = Vec3d(b.mesh.positions[pr.vertex]) - x[pr.vertex];
        moved += length(d) > 0;
        longest = std::max(longest, length(d));
        tangential = std::max(tangential, length(d - pr.frame[0] * dot(d, pr.frame[0])));
      }
    for (size_t v = 0; v < x.size(); ++v) {
      if (checked[v]) continue;
      EXPECT_EQ(a.mesh.positions[v], b.mesh.positions[v]) << "patch " << p << " vertex " << v;
    }
    EXPECT_GE(b.surface_fitted, moved) << "patch " << p;  // some offsets round to the same float
    EXPECT_GT(moved, 0.98 * movable) << "patch " << p << ": " << b.surface_held << " held";
    EXPECT_LE(longest, 0.5 * finest_edge * (1 + 1e-5)) << "patch " << p;
    EXPECT_LT(tangential, 1e-3 * finest_edge) << "patch " << p;
    // What it is for: the finest level nearer the input, in both one-sided RMS distances (bunny
    // patches: 2.1-2.5 dB).
    const partition::Patch in = part->load_patch(static_cast<uint32_t>(p));
    TriangleMesh input, before, after;
    input.positions = in.positions;
    input.triangles = in.triangles;
    before.positions = a.mesh.positions;
    before.triangles = a.mesh.faces.back();
    after.positions = b.mesh.positions;
    after.triangles = b.mesh.faces.back();
    CompareOptions co;
    co.samples = 200000;
    const DistanceReport r0 = compare_meshes(input, before, co), r1 = compare_meshes(input, after, co);
    const double gain_ab = 20 * std::log10(r0.rms_ab / r1.rms_ab), gain_ba = 20 * std::log10(r0.rms_ba / r1.rms_ba);
    EXPECT_GT(gain_ab, 1.0) << "patch " << p;
    EXPECT_GT(gain_ba, 1.0) << "patch " << p;
  }
}

}  // namespace
}  // namespace ooc::test
