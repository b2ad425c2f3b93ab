// Compact coding of a tile's base mesh: its connectivity by region growing and its vertex positions as
// integers on the model's global lattice, predicted by the parallelogram rule.
//
// Connectivity: triangles in breadth-first order over shared edges. For each edge of each decoded
// triangle, the coder says how many new triangles lie across it (usually 0 or 1; more on a
// non-manifold edge), their orientation, and each one's third vertex: a new vertex (numbered in order
// of appearance) or an existing one, chosen among the vertices on the decoded region's front next to
// the edge (a couple of candidates), else by its full index. A new component starts with a free
// triangle. Then a corner flag per boundary vertex and a curve slot per boundary curve (boundary edges
// chained through non-corner vertices).
// Positions: per coordinate the residual against the prediction (the parallelogram across the edge
// the vertex's triangle grew from; the previous vertex for a component's first triangle), as a signed
// adaptive Exp-Golomb code.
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

using LatticePoint = std::array<int64_t, 3>;

struct CodedBase {
  BaseTopology topology;               // in decoding order
  std::vector<LatticePoint> lattice;   // per vertex
  uint64_t edges = 0;                  // distinct undirected edges of the triangles
};

// `curve_edges` in the input numbering; every vertex must be used by a triangle. Appends to `out`;
// `old_of_new[i]` is the input index of decoded vertex i.
CodedBase encode_base(const BaseTopology& input, const std::vector<LatticePoint>& lattice, std::vector<uint8_t>& out,
                      std::vector<uint32_t>& old_of_new);

// Decodes a base of exactly `vertices` vertices and `triangles` triangles; false with the reason when
// the input is truncated or inconsistent.
bool decode_base(std::span<const uint8_t> in, uint32_t vertices, uint32_t triangles, CodedBase& out, std::string* why);

}  // namespace ooc::codec
