// Internal to the remesher: the base mesh as the dual of a geodesic Voronoi tessellation, and the checks
// that make it a 2-manifold with the patch's topology and boundary.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "codec/lloyd.h"

namespace ooc::codec {

struct DualMesh {
  std::vector<Triangle> triangles;     // seed indices, oriented like the input
  std::vector<uint32_t> bad_regions;   // seeds whose regions broke the dual (sorted, unique)
  std::vector<uint32_t> repair_vertices;  // interior patch vertices where a new seed splits a bad triangle
  std::string problem;                 // the first problem found, for reports
  bool ok() const { return problem.empty(); }
};

// `boundary_edges`: the base boundary edges the dual must have (consecutive samples of every curve),
// `boundary_curves`: the curve of each. `euler`: the patch's Euler characteristic.
// Besides being a 2-manifold with the patch's topology and boundary, with `forbid_ears` the dual has no
// triangle with two edges on one curve (an "ear" over three consecutive samples): the patch across
// that curve sees the same three samples and may make the same triangle, and the two would close into
// a pillow whose third edge has four triangles once the patches are welded. (The remesher's
// kEarRepairRounds says in how many rounds; an ear left after them is a risk, not a failure.)
DualMesh build_dual(const PatchSurface& surface, const std::vector<uint32_t>& label, uint32_t seeds,
                    const std::vector<std::pair<uint32_t, uint32_t>>& boundary_edges, const std::vector<int>& boundary_curves,
                    int64_t euler, bool forbid_ears);

}  // namespace ooc::codec
