// Compact coding of a tile's base mesh: its connectivity by region growing, then its vertex positions,
// predicted by the parallelogram rule, on the model's global lattice or in a local frame.
//
// Connectivity: triangles in breadth-first order over shared edges. For each edge of each decoded
// triangle, the coder says how many new triangles lie across it (usually 0 or 1; more on a
// non-manifold edge), their orientation, and each one's third vertex: a new vertex (numbered in order
// of appearance) or an existing one, chosen among the vertices on the decoded region's front next to
// the edge (a couple of candidates), else by its full index. A new component starts with a free
// triangle. Then a corner flag per boundary vertex and a curve slot per boundary curve (boundary edges
// chained through non-corner vertices).
// Positions, after the connectivity (so that the decoder knows which vertices are on the boundary),
// in vertex order, in lattice units ((p - origin) / lattice_step of the model's global lattice):
// - a vertex on the boundary (an edge of one triangle, where patches meet), or one without a
//   triangle to predict it from, is a lattice point: its integer residual per coordinate against
//   the rounded prediction (the parallelogram across the edge its triangle grew from, or the
//   previous vertex), as a signed adaptive Exp-Golomb code. The two patches of a seam thus decode
//   its vertices bitwise-identically.
// - an interior vertex predicted by the parallelogram is quantized in the frame of the triangle it
//   was predicted from: one lattice step along that triangle's normal, `tangent_steps` lattice steps
//   along the two tangents (moving a vertex along the surface hardly changes the surface, as for the
//   wavelet details), closed-loop: later predictions use the reconstructed positions. The
//   reconstruction is double arithmetic in a fixed order (this file is compiled without
//   floating-point contraction), so every decoder reconstructs the same bits.
//
// The stream is one range-coded stream (range_coder.h) with the estimate that codes it shorter.
//
// Contracts: encode_base() returns what decode_base() will produce (the same topology in the new
// numbering, new-to-old vertex map); the decoder never reads outside its input, validates every index
// and stops at the stated vertex and triangle counts, so corrupt input fails cleanly.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "codec/subdivision.h"

namespace ooc::codec {

using LatticeCoordinates = std::array<double, 3>;  // a position in lattice units

struct CodedBase {
  BaseTopology topology;                      // in decoding order
  std::vector<LatticeCoordinates> position;   // per vertex, as decoded: integers on the boundary
  uint64_t edges = 0;                         // distinct undirected edges of the triangles
};

// The encoder's choice of the interior vertices' tangential step, in lattice steps (1 to 255).
constexpr int kMaxTangentSteps = 255;

// `curve_edges` in the input numbering; every vertex must be used by a triangle; `position` in lattice
// units, per input vertex. Appends to `out`; `old_of_new[i]` is the input index of decoded vertex i.
// The result's positions are the decoder's (the encoder's closed loop).
CodedBase encode_base(const BaseTopology& input, const std::vector<LatticeCoordinates>& position, int tangent_steps,
                      std::vector<uint8_t>& out, std::vector<uint32_t>& old_of_new);

// Decodes a base of exactly `vertices` vertices and `triangles` triangles; false with the reason when
// the input is truncated or inconsistent.
bool decode_base(std::span<const uint8_t> in, uint32_t vertices, uint32_t triangles, CodedBase& out, std::string* why);

}  // namespace ooc::codec
