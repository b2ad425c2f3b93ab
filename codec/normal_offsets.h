// Normal offsets: a uniform semi-regular mesh's interior vertices slid along the surface, coarse to
// fine, each onto the line through its butterfly prediction along its detail frame's normal (the
// normal meshes of Guskov, Vidimce, Sweldens and Schröder, 2000, which Khodakovsky and Guskov code
// with one scalar per vertex). Relaxation leaves every vertex a tangential offset from its
// prediction, which the coder pays for in two of its three components and which moves a vertex
// along the surface rather than changing it; on the normal line, those components vanish (up to
// the update steps, which this placement does not see) and the vertex is still on the surface.
//
// A vertex is placed where the line meets the surface near the point its old normal offset would
// give it on the new line ("carried": the vertex as if it moved with its parents): from that point's
// foot, alternate projections onto the line and onto the surface converge to a meeting point when
// the line crosses the surface nearby, and they stop as soon as the line crosses the triangle of the
// current foot (PatchSurface::line_crossing: the meeting point exactly). Where they do not (the line runs along a fold or misses a thin
// part), the vertex takes the carried point's foot. Curve vertices (the seam rule places them) and
// the base do not move; every vertex stays on the surface. Where the lines meet the surface on one
// crease line for all three corners of a finest triangle (the valley of a triangle wave), the triangle
// collapses: its finest-level corners (two or three) keep their relaxed positions. The remesher keeps the result only where
// it is no farther from the input (remesher.h, RemeshOptions::normal_offsets).
//
// Contracts: `foot` gives, per vertex of `mesh`, an input triangle near it (the remesher's feet: the
// walks start there). Deterministic and independent of the thread count (a level's vertices depend
// on the coarser levels only). A mesh with a hierarchy (adaptive) or without levels is left alone.
#pragma once

#include <cstdint>
#include <vector>

#include "codec/patch_surface.h"
#include "codec/remesher.h"
#include "codec/wavelet.h"

namespace ooc::codec {

struct NormalOffsetStats {
  uint32_t placed = 0;   // vertices moved onto their normal line
  uint32_t carried = 0;  // vertices whose line met no surface nearby (the carried point's foot)
  uint32_t restored = 0;  // finest-level vertices kept relaxed: placed, a triangle of theirs collapsed
};

// `wavelet` is ButterflyWavelet(mesh) (its tables are the topology's, so the remesher builds them once
// for this and the surface fit). `placed_foot` (optional) gets, per vertex, the input triangle its
// placed position lies on (`foot` for those that stay).
NormalOffsetStats place_on_normals(const PatchSurface& surface, const std::vector<uint32_t>& foot, double finest_edge, const ButterflyWavelet& wavelet,
                                   SemiRegularMesh& mesh, std::vector<uint32_t>* placed_foot = nullptr);

}  // namespace ooc::codec
