// Normal offsets (codec/normal_offsets.h): interior vertices slid onto the normal lines of their
// predictions, on the surface, seams untouched, and the wavelet's tangential details nearly gone.
#include <tbb/global_control.h>

#include <cmath>

#include "codec/model_remesh.h"
#include "codec/normal_offsets.h"
#include "codec/wavelet.h"
#include "ooc/surface_distance.h"
#include "partition/partition.h"
#include "tests/partition_support.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

// Squared details per component (normal, tangent, tangent), summed over the levels.
std::array<double, 3> detail_energy(const codec::SemiRegularMesh& m) {
  const codec::ButterflyWavelet w(m);
  const auto c = w.forward(std::vector<Vec3d>(m.positions.begin(), m.positions.end()));
  std::array<double, 3> e{};
  for (const auto& level : c.details)
    for (const Vec3d& d : level) e[0] += d.x * d.x, e[1] += d.y * d.y, e[2] += d.z * d.z;
  return e;
}

TEST(NormalOffsets, InteriorVerticesSlideOntoTheirNormalLinesAndTheSeamsStay) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const auto part = partition_of(path, dir, 65536);
  codec::ModelRemeshOptions o;
  o.levels = 4;
  o.snap_distance = 0;  // snapping moves a few vertices afterwards, off their lines
  o.normal_offsets = false;
  o.surface_fit = false;  // it moves the finest levels off the surface afterwards
  const codec::ModelRemesh relaxed = codec::remesh_model(*part, o);
  o.normal_offsets = true;
  const codec::ModelRemesh placed = codec::remesh_model(*part, o);
  ASSERT_EQ(relaxed.patches.size(), placed.patches.size());
  const double finest_edge = placed.summary.base_edge / 16;
  for (size_t p = 0; p < placed.patches.size(); ++p) {
    const codec::RemeshResult& a = relaxed.patches[p].result;
    const codec::RemeshResult& b = placed.patches[p].result;
    ASSERT_FALSE(b.normal_rejected) << "patch " << p;
    ASSERT_EQ(a.mesh.faces, b.mesh.faces);
    ASSERT_EQ(a.mesh.positions.size(), b.mesh.positions.size());
    // Seams and the base do not move; nearly every other vertex is on its line.
    uint32_t interior = 0;
    for (size_t v = 0; v < a.mesh.positions.size(); ++v) {
      if (v < a.mesh.level_end[0] || a.mesh.curve[v] >= 0) {
        EXPECT_EQ(a.mesh.positions[v], b.mesh.positions[v]) << "patch " << p << " vertex " << v;
        continue;
      }
      ++interior;
    }
    EXPECT_EQ(b.normal_placed + b.normal_carried + b.normal_restored, interior);
    EXPECT_GT(b.normal_placed, 0.995 * interior) << b.normal_carried << " carried";
    // Placed vertices lie on their lines (to the placement's tolerance and float rounding) ...
    const codec::ButterflyWavelet w(b.mesh);
    const std::vector<Vec3d> x(b.mesh.positions.begin(), b.mesh.positions.end());
    uint32_t on_line = 0;
    for (int k = 1; k <= w.levels(); ++k)
      for (size_t i = 0; i < w.added(k); ++i) {
        const auto pr = w.prediction(k, i, x);
        if (pr.curve) continue;
        const Vec3d d = x[pr.vertex] - pr.point;
        on_line += length(d - pr.frame[0] * dot(d, pr.frame[0])) < 0.011 * finest_edge;
      }
    EXPECT_GE(on_line, b.normal_placed) << "patch " << p;
    // ... and every vertex on the input surface.
    const partition::Patch in = part->load_patch(static_cast<uint32_t>(p));
    TriangleMesh surface;
    surface.positions = in.positions;
    surface.triangles = in.triangles;
    const TriangleBvh tree(surface);
    double farthest = 0;
    for (const Vec3f& q : b.mesh.positions) farthest = std::max(farthest, std::sqrt(tree.closest(Vec3d(q)).distance2));
    EXPECT_LT(farthest, 1e-4 * finest_edge) << "patch " << p;
    // What it is for: the tangential details (those the update steps leave) are a small part of what
    // relaxation gave them, and the normal ones grow little.
    const auto ea = detail_energy(a.mesh), eb = detail_energy(b.mesh);
    EXPECT_LT(eb[1] + eb[2], 0.1 * (ea[1] + ea[2])) << ea[1] + ea[2] << " -> " << eb[1] + eb[2];
    EXPECT_LT(eb[0], 1.5 * ea[0]) << ea[0] << " -> " << eb[0];
  }
}

// Placement is a function of the mesh alone: the same bytes whatever the thread count.
TEST(NormalOffsets, DeterministicAcrossThreadCounts) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const auto part = partition_of(path, dir, 65536);
  codec::ModelRemeshOptions o;
  o.levels = 3;
  const codec::ModelRemesh many = codec::remesh_model(*part, o);
  codec::ModelRemesh one;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = codec::remesh_model(*part, o);
  }
  ASSERT_EQ(many.patches.size(), one.patches.size());
  for (size_t p = 0; p < many.patches.size(); ++p) {
    EXPECT_EQ(many.patches[p].result.mesh.positions, one.patches[p].result.mesh.positions) << "patch " << p;
    EXPECT_EQ(many.patches[p].result.normal_placed, one.patches[p].result.normal_placed);
  }
}

}  // namespace
}  // namespace ooc::test
