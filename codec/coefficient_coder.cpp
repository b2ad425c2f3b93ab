#include "codec/coefficient_coder.h"

#include <algorithm>
#include <array>
#include <cstdlib>
#include <memory>
#include <stdexcept>

#include "codec/range_coder.h"

namespace ooc::codec {

namespace {

// A magnitude m >= 0: kMagnitudeUnaryBins unary bins, then (m >= kMagnitudeUnaryBins) an Exp-Golomb code of
// x = m - kMagnitudeUnaryBins + 1 whose exponent is unary in context-coded bins (one per exponent, the last shared
// by the larger ones) and whose mantissa bits are raw. The coarse levels' magnitudes are wide (mean ~20
// steps on armadillo's first level); adaptive exponent bins code them near their entropy, where a long
// unary prefix learns slowly and a raw Exp-Golomb prefix pays a bit per octave (BENCHMARKS.md, "Dual-rate
// probabilities and adaptive escapes").
constexpr int kUnary = kMagnitudeUnaryBins;
constexpr int kEscapeBins = 12;
constexpr int kMagnitudeBins = kUnary + kEscapeBins;
constexpr int kNeighbours = 3;  // neighbourhood classes (the previous coefficient and the parents)
// The same level's earlier neighbours, by the sum s of their magnitudes: for zero flags s = 0, s <= 2,
// s > 2; for magnitudes also s <= 6 apart from s > 6 (BENCHMARKS.md, "The same level's neighbours").
constexpr int kZeroLevelClasses = 3;
constexpr int kMagnitudeLevelClasses = 4;

// The contexts of one chunk: [curve][component][neighbourhood][level class] for zero flags and
// magnitude bins.
struct Models {
  BitModel zero[2][3][kNeighbours][kZeroLevelClasses];
  BitModel magnitude[2][3][2][kMagnitudeLevelClasses][kMagnitudeBins];  // [..][neighbourhood small/large][..][bin]
  // Lattice vertices: the coset flag by the normal component's neighbourhood, the odd coset's magnitudes.
  BitModel coset[kNeighbours];
  BitModel half_magnitude[3][2][kMagnitudeBins];
  // Signs: [curve][component][3 x parents' sign sum class + earlier neighbours' sign sum class]
  // (classes: -, 0, +).
  BitModel sign[2][3][9];
};

int sign_class(int s) { return s < 0 ? 0 : (s == 0 ? 1 : 2); }

// The vertex's earlier neighbours on its level (their coded values, as the chunk holds them), per
// component: the classes of their magnitudes' sum and the sum of their signs. Taken once per vertex:
// every earlier vertex is complete when the vertex starts.
struct LevelContext {
  std::array<uint8_t, 3> zero_class{}, magnitude_class{};
  std::array<int8_t, 3> sign_sum{};
};
// Vertex i's: only vertices before it count (for the decoder, the values it has decoded). Without
// branches on the neighbours (their number varies from vertex to vertex): a slot that does not count
// reads vertex 0 and adds nothing.
LevelContext level_context(std::span<const QuantizedDetail> values, size_t i, const EarlierNeighbours& earlier) {
  LevelContext l;
  if (earlier[0] >= i) return l;  // none (ascending, kNoNeighbour last)
  std::array<QuantizedDetail, 4> near{};
  int32_t any = 0;
  for (size_t n = 0; n < 4; ++n) {
    const bool counts = earlier[n] < i;
    const QuantizedDetail& v = values[counts ? earlier[n] : 0];
    for (size_t c = 0; c < 3; ++c) {
      near[n][c] = counts ? v[c] : 0;
      any |= near[n][c];
    }
  }
  if (any == 0) return l;  // the common case at the fine levels
  std::array<int32_t, 3> sum{}, signs{};
  for (const QuantizedDetail& v : near)
    for (size_t c = 0; c < 3; ++c) {
      sum[c] += std::min(std::abs(v[c]), 7);  // the classes end at 6; no overflow
      signs[c] += sign_of(v[c]);
    }
  for (size_t c = 0; c < 3; ++c) {
    l.zero_class[c] = static_cast<uint8_t>(sum[c] == 0 ? 0 : (sum[c] <= 2 ? 1 : 2));
    l.magnitude_class[c] = static_cast<uint8_t>(sum[c] > 6 ? 3 : l.zero_class[c]);
    l.sign_sum[c] = static_cast<int8_t>(signs[c]);
  }
  return l;
}

int neighbourhood(int prev_abs, uint8_t parent) {
  return std::min(kNeighbours - 1, (prev_abs > 0 ? 1 : 0) + (parent > 0 ? 1 : 0) + (parent > 1 ? 1 : 0));
}

}  // namespace

uint8_t parent_class(const QuantizedDetail& a, const QuantizedDetail& b) {
  const int64_t s = int64_t{std::abs(a[0])} + std::abs(a[1]) + std::abs(a[2]) + std::abs(b[0]) + std::abs(b[1]) + std::abs(b[2]);
  return s == 0 ? 0 : (s <= 2 ? 1 : 2);
}

namespace {

BitModel& exponent_bin(BitModel* bins, int exponent) { return bins[kUnary + std::min(exponent, kEscapeBins - 1)]; }

void encode_magnitude(RangeEncoder& enc, BitModel* bins, uint32_t mag) {
  uint32_t b = 0;
  for (; b < kUnary && b < mag; ++b) enc.encode(bins[b], 1);
  if (b < kUnary) {
    enc.encode(bins[b], 0);
    return;
  }
  const uint32_t x = mag - kUnary + 1;
  const int n = 31 - __builtin_clz(x);
  for (int i = 0; i < n; ++i) enc.encode(exponent_bin(bins, i), 0);
  enc.encode(exponent_bin(bins, n), 1);
  for (int i = n - 1; i >= 0; --i) enc.encode_direct((x >> i) & 1, 1);
}

uint32_t decode_magnitude(RangeDecoder& dec, BitModel* bins) {
  uint32_t mag = 0;
  while (mag < kUnary && dec.decode(bins[mag])) ++mag;
  if (mag == kUnary) {
    // The escape; a corrupt stream could ask for more than 30 bits: clamp.
    int zeros = 0;
    while (zeros < 30 && dec.decode(exponent_bin(bins, zeros)) == 0) ++zeros;
    uint32_t x = 1;
    for (int k = 0; k < zeros; ++k) x = (x << 1) | dec.decode_direct(1);
    mag += x - 1;
  }
  return std::min<uint32_t>(mag, 0x3fffffff);
}

void encode_chunk_with(std::span<const QuantizedDetail> q, std::span<const CoefficientContext> ctx, std::span<const EarlierNeighbours> earlier,
                       ComponentMask mask, Estimate estimate, std::vector<uint8_t>& out) {
  RangeEncoder enc(out, estimate);
  auto models = std::make_unique<Models>();
  // The values as the decoder will hold them (a component not coded decodes to 0).
  std::vector<QuantizedDetail> as_decoded(q.begin(), q.end());
  for (size_t i = 0; i < q.size(); ++i)
    for (int c = 0; c < 3; ++c)
      if (!mask.coded(ctx[i].curve, c)) as_decoded[i][static_cast<size_t>(c)] = 0;
  int prev[3] = {0, 0, 0};
  size_t zero_since = 0;  // the vertices from here to the current one are all zero
  for (size_t i = 0; i < q.size(); ++i) {
    const int cv = ctx[i].curve ? 1 : 0;
    const bool lattice = mask.lattice_vertex(ctx[i].curve);
    const LevelContext l = earlier.empty() || earlier[i][0] >= zero_since ? LevelContext{} : level_context(as_decoded, i, earlier[i]);
    if ((as_decoded[i][0] | as_decoded[i][1] | as_decoded[i][2]) != 0) zero_since = i + 1;
    bool odd_coset = false;
    if (lattice) {
      odd_coset = (q[i][0] & 1) != 0;
      enc.encode(models->coset[neighbourhood(prev[0], ctx[i].parent_class)], odd_coset);
    }
    for (int c = 0; c < 3; ++c) {
      if (!mask.coded(ctx[i].curve, c)) continue;
      const int32_t raw = q[i][static_cast<size_t>(c)];
      const int n = neighbourhood(prev[c], ctx[i].parent_class);
      if (odd_coset) {
        enc.encode_direct(raw < 0 ? 1u : 0u, 1);
        encode_magnitude(enc, models->half_magnitude[c][n > 0 ? 1 : 0], (static_cast<uint32_t>(std::abs(raw)) - 1) / 2);
        prev[c] = (std::abs(raw) + 1) / 2;
        continue;
      }
      const int32_t v = lattice ? raw / 2 : raw;
      const auto cc = static_cast<size_t>(c);
      enc.encode(models->zero[cv][c][n][l.zero_class[cc]], v == 0);
      if (v != 0) {
        enc.encode(models->sign[cv][c][3 * sign_class(ctx[i].parent_sign[cc]) + sign_class(l.sign_sum[cc])], v < 0 ? 1 : 0);
        encode_magnitude(enc, models->magnitude[cv][c][n > 0 ? 1 : 0][l.magnitude_class[cc]], static_cast<uint32_t>(std::abs(v)) - 1);
      }
      prev[c] = std::abs(v);
    }
  }
  enc.finish();
}

}  // namespace

void encode_chunk(std::span<const QuantizedDetail> q, std::span<const CoefficientContext> ctx, ComponentMask mask,
                  std::vector<uint8_t>& out, std::span<const EarlierNeighbours> earlier) {
  if (!earlier.empty() && earlier.size() != q.size()) throw std::invalid_argument("encode_chunk: earlier neighbours not one per vertex");
  append_shorter_stream(out, [&](Estimate estimate, std::vector<uint8_t>& bytes) { encode_chunk_with(q, ctx, earlier, mask, estimate, bytes); });
}

size_t decode_chunk(std::span<const uint8_t> in, bool complete, std::span<const CoefficientContext> ctx, ComponentMask mask,
                    std::span<QuantizedDetail> out, std::span<const EarlierNeighbours> earlier) {
  if (!earlier.empty() && earlier.size() != out.size()) throw std::invalid_argument("decode_chunk: earlier neighbours not one per vertex");
  if (mask.codes_nothing()) {  // a dropped level: no symbol, whatever the bytes
    std::fill(out.begin(), out.end(), QuantizedDetail{0, 0, 0});
    return out.size();
  }
  RangeDecoder dec(in);
  auto models = std::make_unique<Models>();
  int prev[3] = {0, 0, 0};
  // The vertices from here to the current one decoded to zero: a vertex whose earlier neighbours all
  // lie there (common at the fine levels) needs no look at them.
  size_t zero_since = 0;
  for (size_t i = 0; i < out.size(); ++i) {
    const int cv = ctx[i].curve ? 1 : 0;
    const bool lattice = mask.lattice_vertex(ctx[i].curve);
    const bool odd_coset = lattice && dec.decode(models->coset[neighbourhood(prev[0], ctx[i].parent_class)]);
    const LevelContext l = earlier.empty() || earlier[i][0] >= zero_since ? LevelContext{} : level_context(out, i, earlier[i]);
    for (int c = 0; c < 3; ++c) {
      if (!mask.coded(ctx[i].curve, c)) {
        out[i][static_cast<size_t>(c)] = 0;
        continue;
      }
      const int n = neighbourhood(prev[c], ctx[i].parent_class);
      int32_t v = 0;
      if (odd_coset) {
        const bool negative = dec.decode_direct(1) != 0;
        const uint32_t mag = std::min<uint32_t>(decode_magnitude(dec, models->half_magnitude[c][n > 0 ? 1 : 0]), 0x1fffffff);
        v = static_cast<int32_t>(2 * mag + 1);
        prev[c] = (v + 1) / 2;
        out[i][static_cast<size_t>(c)] = negative ? -v : v;
        continue;
      }
      const auto cc = static_cast<size_t>(c);
      if (!dec.decode(models->zero[cv][c][n][l.zero_class[cc]])) {
        const bool negative = dec.decode(models->sign[cv][c][3 * sign_class(ctx[i].parent_sign[cc]) + sign_class(l.sign_sum[cc])]) != 0;
        v = static_cast<int32_t>(decode_magnitude(dec, models->magnitude[cv][c][n > 0 ? 1 : 0][l.magnitude_class[cc]]) + 1);
        if (negative) v = -v;
      }
      prev[c] = std::abs(v);
      out[i][static_cast<size_t>(c)] = lattice ? 2 * std::clamp(v, -0x1fffffff, 0x1fffffff) : v;
    }
    if ((out[i][0] | out[i][1] | out[i][2]) != 0) zero_since = i + 1;
    if (!complete && dec.overrun()) {
      // This vertex's decisions may have used bytes that are not there.
      for (size_t j = i; j < out.size(); ++j) out[j] = {0, 0, 0};
      return i;
    }
  }
  return out.size();
}

}  // namespace ooc::codec
