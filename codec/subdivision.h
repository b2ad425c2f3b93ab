// The connectivity of a uniform semi-regular mesh from its base mesh alone: what the decoder knows
// before any position. Level k + 1 splits every edge of level k (each triangle into four); the
// vertices a level adds are numbered in the order the remesher creates them (triangles in order, each
// triangle's edges (0 1), (1 2), (2 0), a vertex on first use), so an encoder that renumbers its base
// vertices and subdivides gets the remesher's mesh in the decoder's numbering.
//
// Boundary: every boundary edge of the base carries a curve slot (a small integer the tile maps to a
// seam and the neighbour across it); the vertex that splits a boundary edge inherits the edge's slot,
// and so do the two halves. Corners (the ends of open curves) are flagged; they are never predicted
// along a curve and never updated.
//
// Contracts: pure, deterministic. subdivide() validates nothing beyond what canonical_mesh() checks:
// the base must be a list of triangles with indices below `vertices`.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "codec/remesher.h"

namespace ooc::codec {

struct BaseTopology {
  uint32_t vertices = 0;
  std::vector<Triangle> triangles;
  std::vector<uint8_t> corner;  // per vertex
  // Every boundary edge (an edge of one triangle) with its curve slot: (min << 32 | max, slot), sorted.
  std::vector<std::pair<uint64_t, int32_t>> curve_edges;

  int32_t slot_of(uint32_t a, uint32_t b) const;  // -1 for an interior edge
};

inline uint64_t edge_key(uint32_t a, uint32_t b) {
  return a < b ? (uint64_t{a} << 32) | b : (uint64_t{b} << 32) | a;
}

// The boundary edges of a triangle list (edges used by exactly one triangle), sorted by key.
std::vector<uint64_t> boundary_edges(const std::vector<Triangle>& triangles);

// Whether subdivide() fills positions and curve parameters with zeros, or leaves them empty (for a
// decoder that keeps positions elsewhere: they are a fifth of the topology's memory).
enum class Positions { zero, none };

// The uniform semi-regular mesh over `base` with `levels` levels: parents, faces per level, curve
// slots (curve[v] >= 0 on the boundary; a corner takes the slot of one of its edges) and corners.
// Positions are zero (or empty: Positions::none).
SemiRegularMesh subdivide(const BaseTopology& base, int levels, Positions positions = Positions::zero);

// The vertex counts subdivide() gives (level_end), from the base alone and without building the levels
// (saturating at UINT32_MAX).
std::vector<uint32_t> level_sizes(uint32_t vertices, const std::vector<Triangle>& triangles, int levels);
// The same from the counts alone: `edges` distinct undirected edges (a non-manifold edge once).
std::vector<uint32_t> level_sizes(uint64_t vertices, uint64_t edges, uint64_t triangles, int levels);

// `mesh` (a remesher's uniform result) in the numbering of subdivide(base): base vertex i is
// mesh vertex old_of_base[i]; every later vertex is found by its parents. Returns false (with the
// reason) when the two do not describe the same mesh.
bool canonical_mesh(const SemiRegularMesh& mesh, const BaseTopology& base, const std::vector<uint32_t>& old_of_base,
                    SemiRegularMesh& out, std::string* why = nullptr);

}  // namespace ooc::codec
