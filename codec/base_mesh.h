// Internal to the remesher: the base mesh as the dual of a geodesic Voronoi tessellation, and the checks
// that make it a 2-manifold with the patch's topology and boundary.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "codec/lloyd.h"

namespace ooc::codec {

struct DualMesh {
  std::vector<Triangle> triangles;     // seed indices, oriented like the input
  std::vector<uint32_t> bad_regions;   // seeds whose regions broke the dual (sorted, unique)
  uint32_t ears_flipped = 0;           // ears whose inner edge was flipped
  uint32_t ears = 0;                   // ears left (the quad across their inner edge would fold)
  std::string problem;                 // the first problem found, for reports
  bool ok() const { return problem.empty(); }
};

// `seed_positions`: one per region (label value); `boundary_edges`: the base boundary edges the dual must
// have (consecutive samples of every curve), `boundary_curves`: the curve of each. `euler`: the patch's
// Euler characteristic. The result is ok() when it is a 2-manifold with the patch's topology and boundary.
//
// Ears: a dual triangle with two edges on one curve (over three consecutive samples a, b, c) leaves b
// with valence 2, and the patch across that curve sees the same three samples and may make the same
// triangle: welded, the two close into a pillow whose edge a-c has four triangles. So the inner edge
// a-c of every ear is flipped to b-d (d across it) where the quad is convex enough at the seed
// positions; the flip changes only interior edges, so the boundary and the topology stay. Ears that
// cannot be flipped are counted in `ears`, not refused.
DualMesh build_dual(const PatchSurface& surface, const std::vector<uint32_t>& label, const std::vector<Vec3d>& seed_positions,
                    const std::vector<std::pair<uint32_t, uint32_t>>& boundary_edges, const std::vector<int>& boundary_curves,
                    int64_t euler);

// The ear flips of build_dual, for any triangles: `curve_of` gives the curve of each boundary edge (as
// (smaller, larger) vertex pairs), `positions` the vertices' positions. Returns the number of flips.
uint32_t flip_ears(const std::vector<Vec3d>& positions, const std::map<std::pair<uint32_t, uint32_t>, int>& curve_of,
                   std::vector<Triangle>& tris);

}  // namespace ooc::codec
