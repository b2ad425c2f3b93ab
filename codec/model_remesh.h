// Remeshing a whole partitioned model: every patch in the oneTBB pool, the seams of patches that had
// to be kept as input triangles switched to "raw" (every seam vertex kept) and their neighbours
// remeshed again, and the patches welded at their seams into one mesh per level.
//
// Contracts: deterministic; patches are remeshed in parallel, one patch in memory per worker.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "codec/remesher.h"
#include "ooc/mesh_io.h"
#include "partition/partition.h"

namespace ooc::codec {

// The base mesh is a simplification of the input: Lloyd moves its seeds over the input's vertices, and with
// about as many seeds as vertices the regions are single vertices that no iteration settles (bunny with one
// level at the default ratio, a base of 0.6 x its vertices: 6.8 s instead of 0.5). The vertex ratio's base
// is capped at this share of the input's vertices (so with 0 or 1 levels the finest level has fewer
// vertices than the ratio asks).
inline constexpr double kMostBaseVertexShare = 0.25;
// The most finest-level vertices per input vertex an explicit base vertex count may ask for, as the
// vertex ratio's range (ooc-build and ooc-remesh refuse more: the finest level is what fills memory).
inline constexpr double kMostVertexRatio = 16;

struct ModelRemeshOptions {
  int levels = 4;
  uint64_t base_vertices = 0;  // for the whole model; 0: vertex_ratio x input vertices / 4^levels (capped: kMostBaseVertexShare)
  double vertex_ratio = 2.5;   // the finest level's vertices over the input's, roughly (fidelity seeds add some)
  double adaptive = 0;
  double curvature_weight = 1.0;
  int fidelity_rounds = 3;     // RemeshOptions::fidelity_rounds
  int thin_part_rounds = 4;    // RemeshOptions::thin_part_rounds
  double snap_distance = 0.25;  // RemeshOptions::snap_distance (finest edges; 0: off)
  bool normal_offsets = true;   // RemeshOptions::normal_offsets
  bool surface_fit = true;      // RemeshOptions::surface_fit
  bool relax_snapped = true;    // RemeshOptions::relax_snapped
};

struct PatchRemesh {
  RemeshResult result;
  std::vector<BoundaryCurve> curves;
  std::vector<uint32_t> seam_of_curve;  // the seam id of each curve (UINT32_MAX: input boundary)
};

struct RemeshSummary {
  double base_edge = 0;
  uint32_t fallbacks = 0;        // patches kept as their input triangles (coarsened: remesher.h)
  uint32_t raw_seams = 0;        // seams that keep every vertex because of them
  uint32_t remeshed_again = 0;   // neighbours remeshed a second time with raw seams
  uint64_t snapped = 0;          // vertices snapped onto input vertices (RemeshOptions::snap_distance)
  uint64_t snap_relaxed = 0;     // their neighbours moved after them (RemeshOptions::relax_snapped)
  uint64_t normal_placed = 0;    // vertices on their normal lines (RemeshOptions::normal_offsets)
  uint64_t normal_carried = 0;   // and those whose line met no surface nearby
  uint64_t normal_restored = 0;  // and those kept relaxed: a triangle of theirs collapsed
  uint32_t normal_rejected = 0;  // patches kept relaxed: the placed mesh was farther from the input
  uint64_t surface_fitted = 0;   // vertices moved off the surface (RemeshOptions::surface_fit)
  uint64_t surface_held = 0;     // and those held at folds
  std::vector<uint64_t> vertices, triangles;  // per level, summed over patches (seam vertices counted per side)
  std::vector<std::string> fallback_reasons;
};

struct ModelRemesh {
  std::vector<PatchRemesh> patches;
  RemeshSummary summary;  // remesh_patches()'s, over these patches
};

// Remeshes every patch in the oneTBB pool, one patch in memory per worker, and hands each result to
// `consume` (from the worker threads; a patch remeshed again with raw seams is handed over again, and
// the last one counts).
RemeshSummary remesh_patches(const partition::Partition& part, const ModelRemeshOptions& options,
                             const std::function<void(uint32_t patch, PatchRemesh&&)>& consume);

// All patches kept in memory (ooc-remesh, tests). `on_patch` (optional) is called after each patch.
ModelRemesh remesh_model(const partition::Partition& part, const ModelRemeshOptions& options,
                         const std::function<void(uint32_t)>& on_patch = {});

// The patches at `level` (clamped to each patch's levels) welded into one mesh: seam vertices, which
// both sides compute bit for bit, become one vertex. So do two seam vertices of one patch at the same
// position: a seam piece shorter than the coder's lattice step decodes to one point on both sides, and
// the triangles it leaves with a repeated vertex are dropped (`dropped`, when given, counts them).
TriangleMesh weld_level(const ModelRemesh& model, int level);
// The same for any meshes, each at its level.
TriangleMesh weld_meshes(const std::vector<const SemiRegularMesh*>& meshes, const std::vector<int>& levels,
                         uint64_t* dropped = nullptr);

// The base edge length remesh_patches() targets: equilateral triangles with the base vertex count of
// the options over the model's area.
double base_edge_for(const partition::Partition& part, const ModelRemeshOptions& options);
// The model's surface area: the sum of its patches'.
double model_area(const partition::Partition& part);

// The number of 1:4 levels `--levels auto` of ooc-build and ooc-remesh gives (not yet the default). A base
// vertex costs the coder about 20 bits, a level-1 detail about 2, so the coarsest base mesh that
// still carries the model's shape gives the smallest file; a base too coarse for the shape (the
// bunny's ears with 5 levels: every later level misses them) caps the quality instead. The rule:
// the most levels, from kFewestAutomaticLevels up to kMostAutomaticLevels, whose base edge is at most
// kAutomaticEdgeShare of the bounding-box diagonal and whose base keeps at least
// kAutomaticBaseVerticesPerPatch vertices per patch on average (the seams need corners); else the
// fewest. With an explicit base vertex count the fewest. Measurements in BENCHMARKS.md ("How many
// levels").
inline constexpr int kFewestAutomaticLevels = 4;
inline constexpr int kMostAutomaticLevels = 6;
inline constexpr double kAutomaticEdgeShare = 0.02;
inline constexpr double kAutomaticBaseVerticesPerPatch = 48;
struct LevelsInput {
  double input_vertices = 0;
  double area = 0;
  double diagonal = 0;
  double patches = 0;
  double vertex_ratio = 2.5;
  uint64_t base_vertices = 0;  // an explicit count (ModelRemeshOptions::base_vertices)
};
int automatic_levels(const LevelsInput& model);
// The same for a partitioned model and the options' vertex ratio and base vertex count.
int automatic_levels(const partition::Partition& part, const ModelRemeshOptions& options);

// The partition and the levels for `--levels`: `asked_levels` >= 0 partitions once
// (`partition_with(patch_faces)`) and keeps them; -1 (auto) takes automatic_levels(), and when that gives
// L > 4 and `patch_faces_free` (no --patch-faces was given), partitions again with 4^(L-4) times
// `patch_faces`, so that each patch's base keeps as many vertices as with 4 levels: with 60-90 base
// vertices per patch half of them lie on seams and the triangles' shapes suffer (10M sphere, 5 levels:
// 83.8% with a minimum angle >= 30 degrees at 65536 faces per patch, 92.9% at 262144; 4 levels: 90.9%).
// Where the memory budget does not hold the larger patches (partition_with throws a resource error)
// the first patch size stays.
struct ChosenPartition {
  std::unique_ptr<partition::Partition> part;
  int levels = kFewestAutomaticLevels;
  uint32_t patch_faces = 0;  // of the partition returned
};
ChosenPartition partition_for_levels(const std::function<std::unique_ptr<partition::Partition>(uint32_t)>& partition_with,
                                     int asked_levels, uint32_t patch_faces, bool patch_faces_free, const ModelRemeshOptions& options);

// The positions of a patch's vertices at `level` when its neighbours are shown at other levels: a seam
// vertex that the neighbour across its seam does not have (added after the neighbour's level) moves
// onto the neighbour's seam edge (the chord between the neighbour's two seam vertices around it, at
// the same arc-length fraction), so that the two sides meet without a crack. `neighbour_level(seam)`
// gives the level shown across each seam.
std::vector<Vec3f> positions_next_to(const PatchRemesh& patch, int level, const std::function<int(uint32_t)>& neighbour_level);

}  // namespace ooc::codec
