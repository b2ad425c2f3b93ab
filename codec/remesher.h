// Semi-regular remeshing of one patch by Lloyd relaxation on its surface (the method of Antonini,
// Payan et al.; ../shared/docs/method.md):
//   1. masses: a third of the area of a vertex's triangles;
//   2. seeds: the boundary curves' base samples (fixed) and interior seeds by farthest-point sampling
//      in a metric that shrinks distances where the curvature is high, so seeds gather there;
//   3. Lloyd: the geodesic Voronoi tessellation of the patch's vertices (multi-source Dijkstra over the
//      edges), seeds moved to the mass centroids of their regions and projected back onto the surface,
//      until the largest move is small or an iteration cap;
//   4. base mesh: the dual of the tessellation (a triangle where three regions meet), checked to be a
//      2-manifold with the patch's Euler characteristic and boundary; where it is not, a seed is added
//      in each offending region and Lloyd runs again; when that fails, the repairs start again from
//      the first seeds and also drop the seeds whose regions border fewer than three others (islands
//      and strips, as in patches a couple of base edges wide);
//   5. refinement: L levels of 1:4 subdivision; new boundary vertices follow the boundary rule
//      (boundary_curve.h), new interior vertices are Lloyd seeds relaxed on the original surface (the
//      connectivity stays that of the subdivision): by geodesic Voronoi regions while a region holds
//      enough of the patch's vertices, then by the dual cells of the subdivision (the Voronoi cells of a
//      nearly regular triangulation) with their centroids projected onto the surface.
//   6. --adaptive EPS subdivides only triangles whose three seeds' regions all weigh at least EPS, with a
//      conforming (red-green) closure.
// A patch that cannot be remeshed (no valid base mesh after the repairs) is kept as its input
// triangles, coarsened by edge collapses (OpenMesh's decimater, decimate.h) to about a base's vertex
// count with every boundary vertex kept (the neighbours then keep that seam raw), or as the input
// triangles themselves where OpenMesh cannot hold them; its levels refine that base like any other,
// and it is reported (RemeshResult::fallback).
//
// Contracts: deterministic (same input and options, same output). Pure function of its inputs; safe
// to call concurrently for different patches.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "codec/boundary_curve.h"
#include "ooc/geometry.h"

namespace ooc::codec {

struct RemeshOptions {
  int levels = 4;
  double base_edge = 0;      // target base edge length (the same for every patch of a model)
  double adaptive = 0;       // EPS (a region mass); 0: uniform subdivision
  double curvature_weight = 1.0;
  int lloyd_iterations = 8;
  double lloyd_tolerance = 0.01;  // of base_edge: Lloyd stops when no seed moves more
  int refine_iterations = 3;
  int repair_rounds = 8;
  // Base repairs (of the repair_rounds) that put seeds into thin parts the base spans (a region wrapping
  // around an ear or a claw, its seed on one side and its mass reaching around the rim; a base triangle
  // folded over one), moving as many seeds from the flattest regions: at the same vertex count, every one
  // of ten draws of each public mesh over 80 dB (BENCHMARKS.md, "Thin parts in the base"). 0: off.
  int thin_part_rounds = 4;
  // Fidelity: when input vertices lie farther than two finest edges from the finished mesh (a spike
  // or a thin extremity the base mesh cut off), or finest edges span six finest edges or more (a
  // triangle bridging a thin part: corners on the surface, middle inside the volume), the patch is
  // remeshed again with base seeds added at the worst of those input vertices and at the input
  // vertices nearest the bridges' middles (one per base edge), up to this many times; a new mesh is
  // kept only when the input vertices' summed squared distance to it, plus the bridges' middles'
  // squared distances to the input weighted by the triangles they span, is smaller. Three: the seeds
  // accumulate, and a fin the second round's seeds left (a horse draw at 73.5 dB) goes with the third's.
  int fidelity_rounds = 3;
  // Feature snapping, last (uniform meshes): an input vertex farther than this many finest edges from
  // the finished mesh pulls a nearby free vertex onto itself (along the surface: onto an input vertex),
  // farthest first, each vertex moved once, none on a boundary curve, none where a triangle around it
  // would turn by more than 75 degrees from the unsnapped mesh. The crests of ridges and creases, which
  // the triangles otherwise cut across, hold most of the remeshing error (armadillo: the farthest 1% of
  // the input vertices, 75% of the squared distance). A quarter edge, not less: at 0.1 the noisy
  // synthetic spheres kept only 87% of their triangles at a minimum angle of 30 degrees (92% unsnapped,
  // 91.5% at 0.25), for 1 dB more. 0: off.
  double snap_distance = 0.25;
  // After snapping, the free corners of the snapped vertices' triangles relaxed again around them (the
  // snapped ones fixed), at most two finest edges each, so that a snap onto a tip shares its stretch
  // instead of leaving spikes: level-4 PSNR horse 84.2 -> 85.1 dB, armadillo 80.6 -> 81.3, the others
  // unchanged (BENCHMARKS.md).
  bool relax_snapped = true;
  // Normal offsets (normal_offsets.h), after the fidelity rounds and before snapping (uniform meshes):
  // every interior vertex slid along the surface onto the normal line of its prediction, so that the
  // coder's tangential details vanish. Kept for a patch when it misses no input vertex and bridges
  // nothing (the fidelity rounds' tests), or else when the input's summed squared distance to it (their
  // measure) grows by at most a quarter.
  bool normal_offsets = true;
  // Surface fit (surface_fit.h), last: the two finest levels' interior vertices moved along their
  // normals, off the surface, so that the mesh comes nearest it in the mean square.
  bool surface_fit = true;
  std::vector<uint32_t> extra_seeds;  // input vertices seeded at the base besides the farthest-point ones
};

// The semi-regular mesh of one patch. Vertices are in level order: the base vertices first, then
// those each level adds; every added vertex splits an edge of the previous level (`parents`).
struct SemiRegularMesh {
  int levels = 0;
  std::vector<Vec3f> positions;
  std::vector<uint32_t> level_end;               // level_end[k]: vertices of levels 0..k
  std::vector<std::array<uint32_t, 2>> parents;  // per vertex (base vertices: {v, v})
  std::vector<Triangle> base;                    // level 0 triangles
  std::vector<std::vector<Triangle>> faces;      // faces[k]: the (conforming) triangles of level k
  // Adaptive meshes only: per level, the triangles of the subdivision hierarchy (before the conforming
  // closure splits the neighbours of refined triangles): the coarse mesh that predicts the next level.
  std::vector<std::vector<Triangle>> hierarchy;
  // Boundary vertices: the curve (index into the input's curves) and arc-length parameter; -1 inside.
  std::vector<int32_t> curve;
  std::vector<double> param;
  std::vector<uint8_t> corner;                   // the end of an open curve (shared by several curves or patches)

  uint32_t vertex_count(int level) const { return level_end[static_cast<size_t>(level)]; }
};

struct RemeshInput {
  std::vector<Vec3f> positions;         // the patch's input vertices
  std::vector<Triangle> triangles;
  std::vector<BoundaryCurve> curves;    // every boundary edge of the patch lies on exactly one curve
};

struct RemeshResult {
  SemiRegularMesh mesh;
  bool fallback = false;
  std::string fallback_reason;
  int repair_rounds = 0;
  uint32_t ears_flipped = 0;            // base triangles over three samples of one curve, flipped (base_mesh.h)
  uint32_t ears_left = 0;               // and those kept because flipping would fold
  int lloyd_iterations = 0;
  uint32_t snapped = 0;                 // vertices moved onto input vertices (RemeshOptions::snap_distance)
  uint32_t snap_relaxed = 0;            // their neighbours moved after them (RemeshOptions::relax_snapped)
  uint32_t normal_placed = 0;           // vertices on their normal lines (RemeshOptions::normal_offsets)
  uint32_t normal_carried = 0;          // and those whose line met no surface nearby
  uint32_t normal_restored = 0;         // and those kept relaxed: a triangle of theirs collapsed
  bool normal_rejected = false;         // the placed mesh was farther from the input: kept relaxed
  uint32_t surface_fitted = 0;          // vertices moved off the surface (RemeshOptions::surface_fit)
  uint32_t surface_held = 0;            // and those of the fitted levels held at folds
  double max_move = 0;                  // of the last Lloyd iteration, relative to base_edge
};

RemeshResult remesh_patch(const RemeshInput& input, const RemeshOptions& options);

// The boundary curves of a patch from its boundary edges: the given seams (global vertex chains, in
// their canonical order) first, then the remaining boundary edges chained between their ends (a
// vertex where the chain meets a seam end or branches) or into loops, each started at its smallest
// global id. `global_ids` are the patch's vertex ids; seam chains use global ids.
struct SeamChain {
  uint64_t key = 0;
  bool closed = false;
  bool raw = false;
  std::vector<uint32_t> global_vertices;
};
std::vector<BoundaryCurve> boundary_curves(const std::vector<Vec3f>& positions, const std::vector<Triangle>& triangles,
                                           const std::vector<uint32_t>& global_ids, const std::vector<SeamChain>& seams);

}  // namespace ooc::codec
