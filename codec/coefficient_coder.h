// Entropy coding of quantized wavelet coefficients (three integer components per vertex) with the
// adaptive binary range coder: per coefficient a zero flag, a sign, and the magnitude as a short unary
// prefix of context-coded bins with an Exp-Golomb escape whose exponent is context-coded too. Contexts: the subband (component, curve or
// not) and two neighbourhoods: the coarser one (the previous coefficient of the chunk and the parents'
// coefficients, which the decoder has from the coarser level) and the same level's (the vertex's
// neighbours on its level that the chunk codes before it: where the remesh misses the input, details
// cluster on the surface, and a surface that bends one way keeps its normal details' signs). The
// sign's context: the signs of the parents' and of those neighbours' same component.
// Levels are kept apart because every chunk starts with fresh contexts.
//
// Contracts: a chunk is coded independently (fresh contexts, its own range coder, with the estimate
// that codes it shorter: range_coder.h), so the chunks of a level decode in parallel. decode_chunk() never reads outside its input and always terminates; a
// corrupt chunk decodes to bounded garbage (the container's checksums catch corruption).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace ooc::codec {

using QuantizedDetail = std::array<int32_t, 3>;

// A magnitude m = |q| - 1 below this is unary in context-coded bins; from it on, the escape (the rate
// model, tile_codec.cpp, counts the same bins).
constexpr int kMagnitudeUnaryBins = 4;

// A vertex's neighbours on its own level that come before it in its chunk, as indices into the chunk
// (ascending; kNoNeighbour fills): at most 4 (a split edge's vertex has 4 neighbours among its level's
// new vertices, 2 on a boundary).
constexpr uint16_t kNoNeighbour = 0xffff;
using EarlierNeighbours = std::array<uint16_t, 4>;
constexpr EarlierNeighbours kNoNeighbours{kNoNeighbour, kNoNeighbour, kNoNeighbour, kNoNeighbour};

struct CoefficientContext {
  uint8_t parent_class = 0;             // 0: parents insignificant, 1: small, 2: large
  bool curve = false;
  std::array<int8_t, 3> parent_sign{};  // per component, the sum of the two parents' signs (-2 .. 2)
};

// Which components a chunk codes, for interior and for curve vertices (bit c: component c); the others
// are zero (a subband dropped by the bit allocation costs nothing). With `lattice` set, an interior
// vertex whose three components are all coded holds a doubled BCC lattice point (quantizer.h): three
// even or three odd integers, coded as a coset flag and then either the halves as usual or, for the
// odd coset, the signs and the magnitudes (|q| - 1) / 2 (no zero flags: no component is zero).
struct ComponentMask {
  uint8_t interior = 7, curve = 7;
  bool lattice = false;
  bool lattice_vertex(bool on_curve) const { return lattice && !on_curve && interior == 7; }
  bool coded(bool on_curve, int c) const { return ((on_curve ? curve : interior) >> c) & 1; }
  bool codes_nothing() const { return interior == 0 && curve == 0; }  // a chunk of a dropped level
};

// Appends the coded chunk to `out`. `earlier`: per vertex its earlier neighbours (empty: none for any).
void encode_chunk(std::span<const QuantizedDetail> q, std::span<const CoefficientContext> ctx, ComponentMask mask,
                  std::vector<uint8_t>& out, std::span<const EarlierNeighbours> earlier = {});
// Decodes out.size() vertices' coefficients from `in`, with the encoder's contexts. When `complete` is
// false, `in` is a prefix of the chunk: the vertices decoded before the decoder needed a byte beyond it
// are kept and the rest set to zero. Returns the number of vertices decoded exactly (out.size() for a
// complete chunk).
size_t decode_chunk(std::span<const uint8_t> in, bool complete, std::span<const CoefficientContext> ctx, ComponentMask mask,
                    std::span<QuantizedDetail> out, std::span<const EarlierNeighbours> earlier = {});

// The parent class from the two parents' coefficients (sum of absolute components).
uint8_t parent_class(const QuantizedDetail& a, const QuantizedDetail& b);

// -1, 0 or 1.
inline int sign_of(int32_t v) { return (v > 0) - (v < 0); }

// The context of a vertex from its two parents' coefficients (zero for a parent in the base mesh).
// Inline: the decoders build one per vertex, and most parents are zero at useful rates.
inline CoefficientContext coefficient_context(const QuantizedDetail& a, const QuantizedDetail& b, bool curve) {
  CoefficientContext c;
  c.curve = curve;
  if ((a[0] | a[1] | a[2] | b[0] | b[1] | b[2]) == 0) return c;
  c.parent_class = parent_class(a, b);
  for (size_t k = 0; k < 3; ++k) c.parent_sign[k] = static_cast<int8_t>(sign_of(a[k]) + sign_of(b[k]));
  return c;
}

}  // namespace ooc::codec
