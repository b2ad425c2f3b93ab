#include "codec/tile_codec.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>
#include <stdexcept>

#include "codec/coefficient_coder.h"
#include "codec/detail_refit.h"
#include "codec/edge_map.h"
#include "codec/quantizer.h"
#include "codec/subdivision.h"
#include "codec/wavelet.h"
#include "ooc/bytes.h"
#include "ooc/radix_sort.h"

namespace ooc::codec {

namespace {

// Sorts magnitudes (non-negative, not NaN) ascending: their bit patterns order like their values.
void sort_magnitudes(std::vector<double>& values) {
  radix_sort_by_key(values, [](double v) {
    uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    return bits;
  });
}

constexpr double kLn2 = 0.69314718055994530942;

// Synthesis gains: the weight of a unit of squared quantization error of a subband, per unit of the
// level's area per vertex, in the surface error the decoder sees. Components: (frame normal, tangent
// along the split edge, tangent across it). Tangential details move a vertex along the surface and
// hardly change it. Calibrated when they were also the allocation's weights (before the closed-loop
// refit), by the measured PSNR at equal rate on the public meshes (BENCHMARKS.md, "Coding"): tangential
// weights of 0.01 to 0.02 were best (0.05: -0.5 dB, 1: -2 dB at 2-4 bpv). They now weigh the estimated
// distortion, and the allocation's weights for hierarchies of up to 4 levels (below) are derived from them.
constexpr double kGain[3][8] = {
    {1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0},
    {0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02},
    {0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02},
};
constexpr double kBaseGain = 1.0;

// The bit allocation's weights differ from those gains, which model the open-loop error (the PSNR
// estimate's): the closed-loop refit (detail_refit.h) absorbs part of a coarse level's quantization error
// into the finer levels' details, so the coarser a level, the less of its error reaches the decoded
// surface. The allocation weighs the normal details of level k of L, and the base (k = 0), by
// kCoarserLevelShare^(L - k), and the tangential details by kTangentialAllocationGain at every level
// (twice the estimate's 0.02; relative to the base's weight, 15 times more). Measured on the five public
// meshes, rate at equal PSNR against the estimate's weights (BENCHMARKS.md, "The allocation's
// weights"): geometric means -2.4%, -2.4%, -3.7% and -5.3% at 60, 65, 70 and 75 dB; a share of 0.5 or
// 0.7 did about as well below 75 dB and 1 point worse there, a tangential gain of 0.08 0.6 points worse,
// and the same share applied to the tangential details too lost most of the gain at 75 dB.
constexpr double kCoarserLevelShare = 0.6;
constexpr double kTangentialAllocationGain = 0.04;
// Chosen at the default 4 levels; at 3 it saves as much (bunny and armadillo 2-4% at 70-75 dB), at 5
// (`--levels 5`, or auto on large models) it was mixed (armadillo 3-6% smaller, bunny 4-11% and the 2M
// sphere up to 4% larger at 60-65 dB), so deeper hierarchies keep the open-loop weights.
constexpr int kMostLevelsWithOwnWeights = 4;

// The interior base vertices' tangential step, in lattice steps (base_coder.h). Measured on bunny and
// armadillo against the 5.0 coder (one lattice step on every axis; rate at equal PSNR, with one
// parallelogram as the prediction): 2 and 3 save 0.3-0.8% at 70 dB and about 2% at 60 dB; 7
// (the details' gain ratio, 1 / sqrt(0.02)) loses 1.5-2% at 70 dB: a base vertex moved along the
// surface moves the finer levels' features with it.
constexpr int kBaseTangentSteps = 2;

std::vector<LatticeCoordinates> in_lattice_units(const std::vector<Vec3d>& p, const CodingParams& params) {
  std::vector<LatticeCoordinates> q(p.size());
  for (size_t i = 0; i < p.size(); ++i)
    for (int c = 0; c < 3; ++c) q[i][static_cast<size_t>(c)] = (p[i][c] - params.origin[c]) / params.lattice_step;
  return q;
}

Vec3d from_lattice(const LatticeCoordinates& q, const CodingParams& params) {
  return {params.origin.x + q[0] * params.lattice_step, params.origin.y + q[1] * params.lattice_step,
          params.origin.z + q[2] * params.lattice_step};
}

double subband_step(const CodingParams& params, int k, int c, int8_t adjust) {
  return params.steps[static_cast<size_t>(k - 1)][static_cast<size_t>(c)] * eighth_octave(adjust);
}


double entropy_bits(double ones, double total) {
  if (total <= 0 || ones <= 0 || ones >= total) return 0;
  const double p = ones / total;
  return -total * (p * std::log2(p) + (1 - p) * std::log2(1 - p));
}

std::vector<Vec3d> to_double(const std::vector<Vec3f>& v) {
  std::vector<Vec3d> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) out[i] = Vec3d(v[i]);
  return out;
}

}  // namespace

double subband_weight(int k, int levels, int component, double vertex_area) {
  if (k == 0) return kBaseGain * vertex_area;
  const int j = std::clamp(levels - k, 0, 7);
  return kGain[component][j] * vertex_area;
}

double allocation_weight(int k, int levels, int component, double vertex_area) {
  if (levels > kMostLevelsWithOwnWeights) return subband_weight(k, levels, component, vertex_area);
  if (k > 0 && component > 0) return kTangentialAllocationGain * vertex_area;
  double share = 1.0;  // by multiplication, not pow(): the same bits everywhere
  for (int i = k; i < levels; ++i) share *= kCoarserLevelShare;
  return share * subband_weight(k, levels, component, vertex_area);
}

int step_exponent(double step, double lattice_step) {
  const double e = 8.0 * std::log2(step / lattice_step);
  if (!(std::fabs(e) <= kMaxStepExponent)) throw std::invalid_argument("coding parameters: a step out of range of the lattice step");
  return static_cast<int>(std::lround(e));
}

double step_at(double lattice_step, int exponent) { return lattice_step * eighth_octave(exponent); }

CodingParams coding_params(const Box3& box, int levels, double lambda, const std::vector<double>& vertex_area) {
  CodingParams p;
  p.levels = levels;
  p.origin = box.lo;
  auto step_for = [&](double w) { return std::sqrt(6.0 * lambda / (w * kLn2)); };
  p.lattice_step = step_for(allocation_weight(0, levels, 0, vertex_area[0]));
  // On the eighth-octave grid of the lattice step (the container stores the exponents).
  for (int k = 1; k <= levels; ++k) {
    std::array<double, 3> s{};
    for (int c = 0; c < 3; ++c) {
      const double step = step_for(allocation_weight(k, levels, c, vertex_area[static_cast<size_t>(k)]));
      s[static_cast<size_t>(c)] = step_at(p.lattice_step, step_exponent(step, p.lattice_step));
    }
    p.steps.push_back(s);
  }
  return p;
}

// --- analysis

TileCoefficients analyse_patch(const SemiRegularMesh& mesh, const std::vector<int32_t>& slot_of_curve) {
  if (!mesh.hierarchy.empty()) throw std::invalid_argument("adaptive semi-regular meshes cannot be coded yet");
  const int levels = static_cast<int>(mesh.level_end.size()) - 1;
  BaseTopology input;
  input.vertices = mesh.level_end[0];
  input.triangles = mesh.base;
  input.corner.assign(mesh.corner.begin(), mesh.corner.begin() + input.vertices);
  // A base boundary edge's curve is that of the vertex splitting it at level 1 (its ends may be corners).
  EdgeMap<uint32_t> split;
  if (levels >= 1)
    for (uint32_t v = mesh.level_end[0]; v < mesh.level_end[1]; ++v) split.emplace(edge_key(mesh.parents[v][0], mesh.parents[v][1]), v);
  auto slot = [&](int32_t curve) {
    if (curve < 0 || static_cast<size_t>(curve) >= slot_of_curve.size()) throw std::invalid_argument("tile analysis: a boundary curve has no slot");
    return slot_of_curve[static_cast<size_t>(curve)];
  };
  for (uint64_t k : boundary_edges(mesh.base)) {
    const auto a = static_cast<uint32_t>(k >> 32), b = static_cast<uint32_t>(k);
    auto it = split.find(k);
    int32_t curve = it != split.end() ? mesh.curve[it->second] : (!mesh.corner[a] ? mesh.curve[a] : mesh.curve[b]);
    input.curve_edges.push_back({k, slot(curve)});
  }
  {
    std::vector<uint8_t> used(input.vertices, 0);
    for (const Triangle& t : input.triangles)
      for (uint32_t v : t) used[v] = 1;
    if (std::find(used.begin(), used.end(), 0) != used.end()) throw std::logic_error("the base mesh has an unused vertex");
  }
  std::vector<uint8_t> scratch;
  std::vector<uint32_t> old_of_new;
  const CodedBase coded = encode_base(input, std::vector<LatticeCoordinates>(input.vertices, LatticeCoordinates{}), 1, scratch, old_of_new);
  SemiRegularMesh canonical;
  std::string why;
  if (!canonical_mesh(mesh, coded.topology, old_of_new, canonical, &why)) throw std::logic_error("tile analysis: " + why);
  const ButterflyWavelet wavelet(canonical);
  const WaveletCoefficients c = wavelet.forward(to_double(canonical.positions));
  TileCoefficients t;
  t.topology = coded.topology;
  t.base = c.base;
  t.level_end = canonical.level_end;
  for (const auto& level : c.details) {
    std::vector<Vec3f> d(level.size());
    for (size_t i = 0; i < level.size(); ++i) d[i] = Vec3f(level[i]);
    t.details.push_back(std::move(d));
  }
  for (uint32_t v = canonical.level_end[0]; v < canonical.positions.size(); ++v) t.on_curve.push_back(canonical.curve[v] >= 0);
  for (const Triangle& tri : canonical.faces.back()) {
    const Vec3d a(canonical.positions[tri[0]]), b(canonical.positions[tri[1]]), cc(canonical.positions[tri[2]]);
    t.area += 0.5 * length(cross(b - a, cc - a));
  }
  return t;
}

void TileCoefficients::serialize(std::vector<uint8_t>& out) const {
  ByteWriter w(out);
  w.varint(topology.vertices);
  w.varint(topology.triangles.size());
  for (const Triangle& t : topology.triangles)
    for (uint32_t v : t) w.varint(v);
  for (uint8_t c : topology.corner) w.put(c);
  w.varint(topology.curve_edges.size());
  for (const auto& [k, s] : topology.curve_edges) {
    w.put(k);
    w.svarint(s);
  }
  for (const Vec3d& p : base) w.put(p);
  w.varint(level_end.size());
  for (uint32_t e : level_end) w.varint(e);
  for (const auto& level : details)
    for (const Vec3f& d : level) w.put(d);
  for (uint8_t c : on_curve) w.put(c);
  w.put(area);
}

bool TileCoefficients::deserialize(std::span<const uint8_t> in, TileCoefficients& t) {
  ByteReader r(in);
  uint64_t n = 0, m = 0;
  if (!r.varint(n) || !r.varint(m) || n > (1u << 31) || m > r.remaining()) return false;
  t = {};
  t.topology.vertices = static_cast<uint32_t>(n);
  t.topology.triangles.resize(m);
  for (Triangle& tri : t.topology.triangles)
    for (uint32_t& v : tri) {
      uint64_t x = 0;
      if (!r.varint(x) || x >= n) return false;
      v = static_cast<uint32_t>(x);
    }
  t.topology.corner.resize(n);
  for (uint8_t& c : t.topology.corner)
    if (!r.get(c)) return false;
  uint64_t e = 0;
  if (!r.varint(e) || e > r.remaining()) return false;
  t.topology.curve_edges.resize(e);
  for (auto& [k, s] : t.topology.curve_edges) {
    int64_t sv = 0;
    if (!r.get(k) || !r.svarint(sv)) return false;
    s = static_cast<int32_t>(sv);
  }
  t.base.resize(n);
  for (Vec3d& p : t.base)
    if (!r.get(p)) return false;
  uint64_t levels = 0;
  if (!r.varint(levels) || levels == 0 || levels > kMaxLevels + 1) return false;
  t.level_end.resize(levels);
  for (uint32_t& x : t.level_end) {
    uint64_t v = 0;
    if (!r.varint(v) || v > UINT32_MAX) return false;
    x = static_cast<uint32_t>(v);
  }
  if (t.level_end[0] != n) return false;
  for (size_t k = 1; k < levels; ++k) {
    if (t.level_end[k] < t.level_end[k - 1]) return false;
    std::vector<Vec3f> d(t.level_end[k] - t.level_end[k - 1]);
    for (Vec3f& x : d)
      if (!r.get(x)) return false;
    t.details.push_back(std::move(d));
  }
  t.on_curve.resize(t.level_end.back() - n);
  for (uint8_t& c : t.on_curve)
    if (!r.get(c)) return false;
  return r.get(t.area) && r.remaining() == 0;
}

// --- rate allocation

void TileRateModel::Curve::at(int m, double& b, double& d) const {
  if (bits.empty()) {
    b = 0;
    d = energy;
    return;
  }
  const int hi = lo + static_cast<int>(bits.size()) - 1;
  if (m > hi) m = hi;  // every coefficient already quantizes to zero there
  if (m < lo) {
    // Finer than the table (16 octaves below the largest coefficient): high-rate extrapolation.
    b = bits.front() + double(count) * (lo - m) / 8.0;
    d = dist.front() * std::exp2(double(m - lo) / 4.0);
    return;
  }
  b = bits[static_cast<size_t>(m - lo)];
  d = dist[static_cast<size_t>(m - lo)];
}

TileRateModel::Curve TileRateModel::measure(std::vector<double> mags, double reference) {
  Curve s;
  s.count = mags.size();
  if (mags.empty()) return s;
  sort_magnitudes(mags);
  const size_t n = mags.size();
  std::vector<double> s1(n + 1, 0.0), s2(n + 1, 0.0);
  for (size_t i = 0; i < n; ++i) {
    s1[i + 1] = s1[i] + mags[i];
    s2[i + 1] = s2[i] + mags[i] * mags[i];
  }
  s.energy = s2[n];
  const double largest = mags.back();
  if (!(largest > 0)) return s;
  // The coarsest useful step zeroes everything: (1 - rounding) step > largest.
  int hi = static_cast<int>(std::ceil(8.0 * std::log2(largest / ((1.0 - kRounding) * reference)))) + 1;
  const int lo = hi - 8 * 16;
  s.lo = lo;
  // Elements with magnitude >= t: n - lower_bound(t).
  auto at_least = [&](double t) { return static_cast<size_t>(mags.end() - std::lower_bound(mags.begin(), mags.end(), t)); };
  auto index_of = [&](double t) { return static_cast<size_t>(std::lower_bound(mags.begin(), mags.end(), t) - mags.begin()); };
  for (int m = lo; m <= hi; ++m) {
    const double step = reference * eighth_octave(m);
    double bits = 0, dist = 0;
    const size_t nz = at_least((1.0 - kRounding) * step);
    bits += entropy_bits(double(nz), double(n)) + double(nz);  // zero flags, signs
    // Zero bin.
    const size_t z_end = n - nz;
    dist += s2[z_end];
    // Bins q = 1..16 exactly, the rest at the high-rate error.
    size_t begin = z_end;
    for (int q = 1; q <= 16 && begin < n; ++q) {
      const size_t end = q < 16 ? index_of((q + 1 - kRounding) * step) : n;
      const double c = double(end - begin);
      if (q < 16) {
        const double r = (q - kBias) * step;
        dist += (s2[end] - s2[begin]) - 2 * r * (s1[end] - s1[begin]) + c * r * r;
      } else {
        dist += c * step * step * (1.0 / 12 + (0.5 - kRounding + kBias) * (0.5 - kRounding + kBias));
      }
      begin = end;
    }
    // Unary magnitude bins: bin t decides |q| >= t + 2 among |q| >= t + 1.
    for (int t = 0; t < kMagnitudeUnaryBins; ++t) {
      const double total = double(at_least((t + 1 - kRounding) * step));
      if (total == 0) break;
      const double ones = double(at_least((t + 2 - kRounding) * step));
      bits += entropy_bits(ones, total);
    }
    // The escape of x = |q| - kMagnitudeUnaryBins >= 1: exponent bin j decides x >= 2^(j+1) among
    // x >= 2^j; every x >= 2^(j+1) pays one raw mantissa bit more.
    for (int j = 0; j < 31; ++j) {
      const double total = double(at_least((std::ldexp(1.0, j) + kMagnitudeUnaryBins - kRounding) * step));
      if (total == 0) break;
      const double more = double(at_least((std::ldexp(1.0, j + 1) + kMagnitudeUnaryBins - kRounding) * step));
      bits += entropy_bits(more, total) + more;
    }
    s.bits.push_back(bits);
    s.dist.push_back(dist);
  }
  return s;
}

TileRateModel::TileRateModel(const TileCoefficients& t, const CodingParams& reference) {
  const int levels = static_cast<int>(t.details.size());
  for (int k = 1; k <= levels; ++k) {
    const auto& d = t.details[static_cast<size_t>(k - 1)];
    const uint32_t first = t.level_end[static_cast<size_t>(k - 1)] - t.level_end[0];
    const double area = t.area / std::max<double>(1.0, t.level_end[static_cast<size_t>(k)]);
    std::array<std::array<Curve, 2>, 3> level;
    std::array<std::array<double, 2>, 3> w{}, physical{};
    for (int c = 0; c < 3; ++c)
      for (int curve = 0; curve < 2; ++curve) {
        std::vector<double> mags;
        for (size_t i = 0; i < d.size(); ++i)
          if (t.on_curve[first + i] == curve) mags.push_back(std::fabs(double(d[i][c])));
        level[static_cast<size_t>(c)][static_cast<size_t>(curve)] = measure(std::move(mags), reference.steps[static_cast<size_t>(k - 1)][static_cast<size_t>(c)]);
        w[static_cast<size_t>(c)][static_cast<size_t>(curve)] = allocation_weight(k, levels, c, area);
        physical[static_cast<size_t>(c)][static_cast<size_t>(curve)] = subband_weight(k, levels, c, area);
      }
    curves_.push_back(std::move(level));
    weight_.push_back(w);
    distortion_weight_.push_back(physical);
  }
  // The base: its real size at two qualities (in between and beyond, linear in the quality: each
  // coordinate's residual loses 1/8 bit per step of the grid), never below the connectivity alone.
  base_vertices_ = t.topology.vertices;
  lattice0_ = reference.lattice_step;
  auto base_bits = [&](const CodingParams& p, bool zero) {
    const std::vector<LatticeCoordinates> position = zero ? std::vector<LatticeCoordinates>(t.base.size(), LatticeCoordinates{}) : in_lattice_units(t.base, p);
    std::vector<uint8_t> bytes;
    std::vector<uint32_t> order;
    encode_base(t.topology, position, kBaseTangentSteps, bytes, order);
    return 8.0 * double(bytes.size());
  };
  base_bits0_ = base_bits(reference, false);
  base_bits64_ = base_bits(at_quality(reference, 64), false);
  base_connectivity_ = base_bits(reference, true);
  base_weight_ = subband_weight(0, levels, 0, t.area / std::max<double>(1.0, t.level_end[0]));
  overhead_bits_ = 8.0 * (8 + 3 * levels);
  for (int k = 1; k <= levels; ++k) {
    const uint32_t n = t.level_end[static_cast<size_t>(k)] - t.level_end[static_cast<size_t>(k - 1)];
    overhead_bits_ += 16.0 * ((n + kChunkVertices - 1) / kChunkVertices);
  }
}

RatePoint TileRateModel::estimate(int quality, double lambda, StepAdjustments* adjust, CurveEstimate curve) const {
  RatePoint r;
  const size_t levels = curves_.size();
  if (adjust) adjust->assign(levels, {0, 0, 0});
  for (size_t k = 0; k < levels; ++k)
    for (int c = 0; c < 3; ++c) {
      const auto& pair = curves_[k][static_cast<size_t>(c)];
      const auto& w = weight_[k][static_cast<size_t>(c)];
      const auto& wd = distortion_weight_[k][static_cast<size_t>(c)];
      double b = 0, d = 0;
      // Interior: the adjustment with the least D + lambda R (allocation weights), or dropping the subband.
      const Curve& s = pair[0];
      double best = w[0] * s.energy, best_bits = 0, best_dist = wd[0] * s.energy;
      int best_j = kDropped;
      if (s.count > 0) {
        const int hi = s.lo + static_cast<int>(s.bits.size()) - 1;
        for (int j = -127; j <= 127; ++j) {
          if (quality + j > hi && j > -127) {
            // Coarser than the table: every coefficient is zero; dropping is as good and cheaper.
            break;
          }
          s.at(quality + j, b, d);
          const double cost = w[0] * d + lambda * b;
          if (cost < best) {
            best = cost;
            best_bits = b;
            best_dist = wd[0] * d;
            best_j = j;
          }
        }
      }
      r.bits += best_bits;
      r.distortion += best_dist;
      if (adjust) (*adjust)[k][static_cast<size_t>(c)] = static_cast<int8_t>(best_j);
      // Curve subband.
      const int jc = curve == CurveEstimate::like_interior ? best_j : 0;
      if (jc == kDropped) {
        r.distortion += wd[1] * pair[1].energy;
      } else {
        pair[1].at(quality + jc, b, d);
        r.bits += b;
        r.distortion += wd[1] * d;
      }
    }
  r.bits += std::max(base_connectivity_, base_bits0_ + (base_bits64_ - base_bits0_) * quality / 64.0) + overhead_bits_;
  const double step = lattice0_ * eighth_octave(quality);
  r.distortion += base_weight_ * base_vertices_ * 3 * step * step / 12.0;
  return r;
}

// --- coding

void earlier_neighbours(const SemiRegularMesh& mesh, int k, std::span<EarlierNeighbours> out) {
  const uint32_t lo = mesh.level_end[static_cast<size_t>(k - 1)], hi = mesh.level_end[static_cast<size_t>(k)];
  if (out.size() != hi - lo) throw std::invalid_argument("earlier_neighbours: the output has not the level's size");
  // Into the later vertex's list, kept ascending; of more than 4 (only around a non-manifold edge) the
  // 4 smallest, whatever the faces' order.
  auto add = [&](uint32_t later, uint32_t earlier) {
    if ((later - lo) / kChunkVertices != (earlier - lo) / kChunkVertices) return;
    const auto j = static_cast<uint16_t>((earlier - lo) % kChunkVertices);
    EarlierNeighbours& e = out[later - lo];
    if (e[3] <= j) return;
    for (size_t p = 0; p < 4; ++p) {
      if (e[p] == j) return;
      if (e[p] > j) {
        for (size_t q = 3; q > p; --q) e[q] = e[q - 1];
        e[p] = j;
        return;
      }
    }
  };
  auto add_middle = [&](const Triangle& t) {
    const uint32_t a = std::min({t[0], t[1], t[2]}), c = std::max({t[0], t[1], t[2]});
    const uint32_t b = t[0] ^ t[1] ^ t[2] ^ a ^ c;
    add(b, a);
    add(c, a);
    add(c, b);
  };
  // subdivide()'s layout: triangle t's children are 4t .. 4t + 3, the middle one last; a quarter of
  // the level's triangles to read. Any other layout: every triangle whose corners are all new.
  // Its vertices are numbered on first use in triangle order, so a vertex's entry is cleared when the
  // walk first meets it (no pass over the whole table first).
  const std::vector<Triangle>& fine = mesh.faces[static_cast<size_t>(k)];
  const size_t coarse = mesh.faces[static_cast<size_t>(k - 1)].size();
  bool layout = fine.size() == 4 * coarse;
  uint32_t next = lo;  // the next vertex to be met first
  for (size_t t = 0; layout && t < coarse; ++t) {
    const Triangle& m = fine[4 * t + 3];
    for (const uint32_t v : m) {
      if (v == next) out[next++ - lo] = kNoNeighbours;
      else if (v > next || v < lo) layout = false;
    }
    if (layout) add_middle(m);
  }
  if (layout && next == hi) return;
  std::fill(out.begin(), out.end(), kNoNeighbours);
  for (const Triangle& t : fine)
    if (t[0] >= lo && t[1] >= lo && t[2] >= lo) add_middle(t);  // a corner triangle's new pair is the middle one's too
}

std::vector<EarlierNeighbours> earlier_neighbours(const SemiRegularMesh& mesh, int k) {
  std::vector<EarlierNeighbours> out(mesh.level_end[static_cast<size_t>(k)] - mesh.level_end[static_cast<size_t>(k - 1)]);
  earlier_neighbours(mesh, k, out);
  return out;
}

namespace {

// The curve subbands' adjustment of level k, component c (the model's, shared by every tile).
int8_t curve_adjustment(const CodingParams& params, int k, int c) {
  const auto i = static_cast<size_t>(k - 1);
  return i < params.curve_adjust.size() ? params.curve_adjust[i][static_cast<size_t>(c)] : int8_t{0};
}

// The dequantization steps of levels 1..levels: [k - 1][curve][component], 0 for a dropped subband.
// Curve subbands use the model's adjustments (both patches of a seam must quantize alike).
std::vector<std::array<std::array<double, 3>, 2>> step_table(const CodingParams& params, const StepAdjustments& adjust, int levels) {
  std::vector<std::array<std::array<double, 3>, 2>> steps(static_cast<size_t>(levels));
  for (int k = 1; k <= levels; ++k)
    for (int comp = 0; comp < 3; ++comp) {
      const int8_t j = adjust[static_cast<size_t>(k - 1)][static_cast<size_t>(comp)];
      const int8_t jc = curve_adjustment(params, k, comp);
      steps[static_cast<size_t>(k - 1)][0][static_cast<size_t>(comp)] = j == kDropped ? 0.0 : subband_step(params, k, comp, j);
      steps[static_cast<size_t>(k - 1)][1][static_cast<size_t>(comp)] = jc == kDropped ? 0.0 : subband_step(params, k, comp, jc);
    }
  return steps;
}

// Level k's dequantized details (one per vertex it adds); steps[k - 1][curve][component] (0: the
// subband is dropped). With the lattice quantizer, interior vertices of a level that codes all three
// components hold doubled lattice points.
std::vector<Vec3d> dequantized_level(const SemiRegularMesh& mesh, const std::vector<QuantizedDetail>& q,
                                     const std::vector<std::array<std::array<double, 3>, 2>>& steps, int k, Quantizer quantizer) {
  std::vector<Vec3d> d;
  const auto& level_steps = steps[static_cast<size_t>(k - 1)];
  for (uint32_t v = mesh.level_end[static_cast<size_t>(k - 1)]; v < mesh.level_end[static_cast<size_t>(k)]; ++v) {
    const bool curve = mesh.curve[v] >= 0;
    const auto x = dequantize_detail(q[v], level_steps[curve ? 1 : 0].data(), quantizer == Quantizer::lattice && !curve);
    d.push_back(Vec3d{x[0], x[1], x[2]});
  }
  return d;
}

// Dequantized coefficients of a tile: the base as given, every level's details by dequantized_level().
WaveletCoefficients dequantized(const SemiRegularMesh& mesh, const std::vector<Vec3d>& base, const std::vector<QuantizedDetail>& q,
                                const std::vector<std::array<std::array<double, 3>, 2>>& steps, int levels, Quantizer quantizer) {
  WaveletCoefficients c;
  c.base = base;
  for (int k = 1; k <= levels; ++k) c.details.push_back(dequantized_level(mesh, q, steps, k, quantizer));
  return c;
}

std::vector<CoefficientContext> contexts(const SemiRegularMesh& mesh, const std::vector<QuantizedDetail>& q, uint32_t begin, uint32_t end) {
  std::vector<CoefficientContext> ctx(end - begin);
  const uint32_t n0 = mesh.level_end[0];
  for (uint32_t v = begin; v < end; ++v) {
    const uint32_t a = mesh.parents[v][0], b = mesh.parents[v][1];
    const QuantizedDetail zero{0, 0, 0};
    ctx[v - begin] = coefficient_context(a >= n0 ? q[a] : zero, b >= n0 ? q[b] : zero, mesh.curve[v] >= 0);
  }
  return ctx;
}

ComponentMask mask_of(const std::array<int8_t, 3>& adjust, const CodingParams& params, int k) {
  ComponentMask m;
  m.lattice = params.quantizer == Quantizer::lattice;
  m.interior = 0;
  m.curve = 0;
  for (int c = 0; c < 3; ++c) {
    if (adjust[static_cast<size_t>(c)] != kDropped) m.interior |= static_cast<uint8_t>(1 << c);
    if (curve_adjustment(params, k, c) != kDropped) m.curve |= static_cast<uint8_t>(1 << c);
  }
  return m;
}

// Positions of the finest level when the mesh is shown at level k: the level's vertices, and every
// finer vertex at the midpoint of its parents (the flat level-k triangles).
void flatten_beyond(const SemiRegularMesh& mesh, int k, std::vector<Vec3d>& x) {
  for (uint32_t v = mesh.level_end[static_cast<size_t>(k)]; v < x.size(); ++v) x[v] = (x[mesh.parents[v][0]] + x[mesh.parents[v][1]]) * 0.5;
}

}  // namespace

EncodedTile encode_tile(const TileCoefficients& tile, const CodingParams& params, double lambda) {
  StepAdjustments adjust;
  TileRateModel(tile, params).estimate(0, lambda, &adjust);
  return encode_tile(tile, params, adjust, true);
}

namespace {

// A level's share of interior vertices with a nonzero normal detail from which the refit takes the
// finer levels as empty (detail_refit.h; 10% and 25% gave rates within 3% of each other, BENCHMARKS.md).
constexpr double kSignificantShare = 0.1;

// The closed-loop refit (detail_refit.h), level by level from the one below the finest level whose
// normal details are significant after open-loop quantization (kSignificantShare; refitting the
// coarser ones too gave the same rates, BENCHMARKS.md): level k's interior normal details are
// refitted, against every vertex of the finest level, with the coarser levels as the decoder will have
// them (the base as coded, their quantized details) and the finer ones as expected: as the forward
// transform gave them up to that significant level, zero beyond it (the allocation leaves those nearly
// empty, so the decoder shows their butterfly surface). Each refitted level is quantized again
// (quantize_level) before the next is refitted.
template <class Quantize>
void refit_closed_loop(const TileCoefficients& tile, const SemiRegularMesh& mesh, const ButterflyWavelet& wavelet, const WaveletCoefficients& open_loop,
                       const std::vector<Vec3d>& target, const std::vector<Vec3d>& coded_base,
                       const std::vector<std::array<std::array<double, 3>, 2>>& steps, Quantizer quantizer,
                       const std::vector<QuantizedDetail>& q, Quantize&& quantize_level) {
  const int levels = static_cast<int>(tile.details.size());
  auto interior_normal_kept = [&](int k) { return steps[static_cast<size_t>(k - 1)][0][0] != 0; };
  int significant = 1;
  for (int k = levels; k >= 1; --k) {
    size_t interior = 0, nonzero = 0;
    for (uint32_t v = mesh.level_end[static_cast<size_t>(k - 1)]; v < mesh.level_end[static_cast<size_t>(k)]; ++v)
      if (mesh.curve[v] < 0) {
        ++interior;
        nonzero += q[v][0] != 0;
      }
    if (interior > 0 && double(nonzero) >= kSignificantShare * double(interior)) {
      significant = k;
      break;
    }
  }
  // The levels as expected: finer than the significant one, the interior details zero. Each level then
  // becomes its dequantized self once coded, for the finer levels' refits.
  WaveletCoefficients state = open_loop;
  state.base = coded_base;
  for (int j = significant + 1; j <= levels; ++j) {
    auto& d = state.details[static_cast<size_t>(j - 1)];
    for (size_t i = 0; i < d.size(); ++i)
      if (mesh.curve[mesh.level_end[static_cast<size_t>(j - 1)] + i] < 0) d[i] = Vec3d{};
  }
  TileCoefficients refitted = tile;
  std::vector<Vec3d> coarse = coded_base;  // levels 0 .. k - 1 as the decoder will have them
  for (int k = 1; k <= levels; ++k) {
    auto& d = state.details[static_cast<size_t>(k - 1)];
    if (interior_normal_kept(k) && k >= significant - 1) {
      d = open_loop.details[static_cast<size_t>(k - 1)];  // what the change is to
      const std::vector<double> change = refit_normal_details(wavelet, coarse, state, target, k, levels);
      auto& r = refitted.details[static_cast<size_t>(k - 1)];
      for (size_t i = 0; i < r.size(); ++i) r[i].x = static_cast<float>(double(r[i].x) + change[i]);
      quantize_level(k, refitted);
    }
    d = dequantized_level(mesh, q, steps, k, quantizer);
    if (k < levels) wavelet.inverse_level(k, &d, coarse);
  }
}

SemiRegularMesh subdivided(const TileCoefficients& tile) {
  const int levels = static_cast<int>(tile.details.size());
  if (levels > kMaxLevels) throw std::invalid_argument("tile levels exceed the coding parameters");
  SemiRegularMesh mesh = subdivide(tile.topology, levels);
  if (mesh.level_end != tile.level_end) throw std::logic_error("tile levels do not match its base");
  return mesh;
}

}  // namespace

TileEncoder::TileEncoder(const TileCoefficients& tile, Refit refit) : tile_(tile), refit_(refit), mesh_(subdivided(tile)), wavelet_(mesh_) {
  const int levels = static_cast<int>(tile.details.size());
  open_loop_.base = tile.base;
  for (const auto& level : tile.details) open_loop_.details.push_back(to_double(level));
  target_ = wavelet_.inverse(open_loop_, levels);
  for (int k = 1; k <= levels; ++k) earlier_.push_back(earlier_neighbours(mesh_, k));
}

const std::vector<Vec3d>& TileEncoder::error_axes() const {
  std::call_once(error_axes_once_, [&] {
    // The finest triangles' normals, scaled so that the squares of the errors along them sum to the
    // integral (a linear e over a triangle of area A integrates e^2 to A / 6 (e0^2 + e1^2 + e2^2 +
    // e0 e1 + e1 e2 + e2 e0)).
    const auto& faces = mesh_.faces[static_cast<size_t>(tile_.details.size())];
    error_axis_.resize(faces.size());
    for (size_t i = 0; i < faces.size(); ++i) {
      const Triangle& t = faces[i];
      const Vec3d n = cross(target_[t[1]] - target_[t[0]], target_[t[2]] - target_[t[0]]);  // twice the area
      error_axis_[i] = normalized(n) * std::sqrt(length(n) / 12.0);
    }
  });
  return error_axis_;
}

EncodedTile encode_tile(const TileCoefficients& tile, const CodingParams& params, const StepAdjustments& adjust, bool with_errors, Refit refit) {
  return TileEncoder(tile, refit).encode(params, adjust, with_errors);
}

EncodedTile TileEncoder::encode(const CodingParams& params, const StepAdjustments& adjust, bool with_errors, double* distortion) const {
  const TileCoefficients& tile = tile_;
  const SemiRegularMesh& mesh = mesh_;
  const int levels = static_cast<int>(tile.details.size());
  if (levels > kMaxLevels || static_cast<int>(params.steps.size()) < levels || adjust.size() != static_cast<size_t>(levels))
    throw std::invalid_argument("tile levels exceed the coding parameters");
  // Base.
  std::vector<uint8_t> base_bytes;
  std::vector<uint32_t> order;
  const CodedBase coded = encode_base(tile.topology, in_lattice_units(tile.base, params), kBaseTangentSteps, base_bytes, order);
  for (uint32_t i = 0; i < order.size(); ++i)
    if (order[i] != i) throw std::logic_error("the base coder renumbered a canonical base");
  // Details, with the steps the decoder derives (0: a dropped subband).
  const auto steps = step_table(params, adjust, levels);
  std::vector<QuantizedDetail> q(mesh.positions.size(), QuantizedDetail{0, 0, 0});
  auto quantize_level = [&](int k, const TileCoefficients& from) {
    const uint32_t first = mesh.level_end[static_cast<size_t>(k - 1)];
    const auto& d = from.details[static_cast<size_t>(k - 1)];
    const bool lattice_level = mask_of(adjust[static_cast<size_t>(k - 1)], params, k).lattice_vertex(false);
    for (uint32_t i = 0; i < d.size(); ++i) {
      const uint32_t v = first + i;
      const bool curve = mesh.curve[v] >= 0;
      const auto& step = steps[static_cast<size_t>(k - 1)][curve ? 1 : 0];
      if (!curve && lattice_level) {
        const double x[3] = {d[i][0], d[i][1], d[i][2]};
        q[v] = lattice_quantize(x, step.data());
        continue;
      }
      for (int c = 0; c < 3; ++c)
        q[v][static_cast<size_t>(c)] = step[static_cast<size_t>(c)] == 0 ? 0 : quantize(d[i][c], step[static_cast<size_t>(c)]);
    }
  };
  for (int k = 1; k <= levels; ++k) quantize_level(k, tile);
  // The base as the decoder will have it: the refit's starting point and the level errors'.
  std::vector<Vec3d> base(coded.position.size());
  for (size_t i = 0; i < base.size(); ++i) base[i] = from_lattice(coded.position[i], params);
  if (refit_ == Refit::closed_loop && levels >= 1) refit_closed_loop(tile, mesh, wavelet_, open_loop_, target_, base, steps, params.quantizer, q, quantize_level);
  std::vector<std::vector<uint8_t>> chunks;
  std::vector<std::vector<uint32_t>> chunk_sizes(static_cast<size_t>(levels));
  for (int k = 1; k <= levels; ++k) {
    const uint32_t begin = mesh.level_end[static_cast<size_t>(k - 1)], end = mesh.level_end[static_cast<size_t>(k)];
    for (uint32_t c0 = begin; c0 < end; c0 += kChunkVertices) {
      const uint32_t c1 = std::min(end, c0 + kChunkVertices);
      const auto ctx = contexts(mesh, q, c0, c1);
      std::vector<uint8_t> bytes;
      encode_chunk(std::span<const QuantizedDetail>(q.data() + c0, c1 - c0), ctx, mask_of(adjust[static_cast<size_t>(k - 1)], params, k),
                   bytes, std::span<const EarlierNeighbours>(earlier_[static_cast<size_t>(k - 1)]).subspan(c0 - begin, c1 - c0));
      chunk_sizes[static_cast<size_t>(k - 1)].push_back(static_cast<uint32_t>(bytes.size()));
      chunks.push_back(std::move(bytes));
    }
  }
  EncodedTile out;
  out.base_vertices = tile.topology.vertices;
  out.base_triangles = static_cast<uint32_t>(tile.topology.triangles.size());
  ByteWriter w(out.bytes);
  w.varint(tile.topology.vertices);
  w.varint(tile.topology.triangles.size());
  w.varint(static_cast<uint64_t>(levels));
  w.varint(base_bytes.size());
  w.bytes(base_bytes);
  for (int k = 1; k <= levels; ++k) {
    for (int c = 0; c < 3; ++c) w.put(adjust[static_cast<size_t>(k - 1)][static_cast<size_t>(c)]);
    for (uint32_t s : chunk_sizes[static_cast<size_t>(k - 1)]) w.varint(s);
  }
  out.level_end.push_back(static_cast<uint32_t>(out.bytes.size()));
  size_t ci = 0;
  for (int k = 1; k <= levels; ++k) {
    for (size_t i = 0; i < chunk_sizes[static_cast<size_t>(k - 1)].size(); ++i) w.bytes(chunks[ci++]);
    out.level_end.push_back(static_cast<uint32_t>(out.bytes.size()));
  }
  out.level_error.assign(static_cast<size_t>(levels) + 1, 0.0f);
  if (!with_errors && !distortion) return out;
  const WaveletCoefficients dq = dequantized(mesh, base, q, steps, levels, params.quantizer);
  const ButterflyWavelet& wavelet = wavelet_;
  const std::vector<Vec3d> finest = wavelet.inverse(dq, levels);
  if (distortion) {
    double sum = 0;
    const auto& faces = mesh.faces[static_cast<size_t>(levels)];
    const std::vector<Vec3d>& axes = error_axes();
    for (size_t i = 0; i < faces.size(); ++i) {
      const Triangle& t = faces[i];
      double e[3];
      for (int c = 0; c < 3; ++c) e[c] = dot(finest[t[c]] - target_[t[c]], axes[i]);
      sum += e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[0] * e[1] + e[1] * e[2] + e[2] * e[0];
    }
    *distortion = sum;
  }
  if (!with_errors) return out;
  // The error left at each level: against the finest decoded surface.
  for (int k = 0; k < levels; ++k) {
    std::vector<Vec3d> x = wavelet.inverse(dq, k);
    x.resize(finest.size());
    flatten_beyond(mesh, k, x);
    double worst = 0;
    for (size_t v = 0; v < x.size(); ++v) worst = std::max(worst, length(x[v] - finest[v]));
    out.level_error[static_cast<size_t>(k)] = static_cast<float>(worst);
  }
  // Never less at a coarser level than at a finer one (the update step can leave a coarser level's
  // largest displacement a little under the next one's): the selection takes the coarsest level within
  // the pixel error, which stays right only when the errors fall with the level.
  for (int k = levels - 2; k >= 0; --k)
    out.level_error[static_cast<size_t>(k)] = std::max(out.level_error[static_cast<size_t>(k)], out.level_error[static_cast<size_t>(k + 1)]);
  return out;
}

bool TileLayout::codes(int k) const {
  const auto& level = chunks.at(static_cast<size_t>(k - 1));
  return std::any_of(level.begin(), level.end(), [](const Chunk& c) { return !c.mask.codes_nothing(); });
}

bool parse_tile(std::span<const uint8_t> bytes, const CodingParams& params, int max_level, TileLayout& out, std::string* why,
                Positions positions) {
  auto fail = [&](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  ByteReader r(bytes);
  uint64_t n0 = 0, t0 = 0, levels = 0, base_size = 0;
  if (!r.varint(n0) || !r.varint(t0) || !r.varint(levels) || !r.varint(base_size)) return fail("tile header truncated");
  if (n0 == 0 || n0 > (1u << 28) || t0 == 0 || t0 > (1u << 29) || levels > kMaxLevels) return fail("tile header out of range");
  if (static_cast<int>(levels) > params.levels || params.steps.size() < levels) return fail("tile has more levels than the model");
  if (base_size > r.remaining()) return fail("tile truncated inside its base mesh");
  CodedBase base;
  std::string base_why;
  if (!decode_base(r.rest().first(base_size), static_cast<uint32_t>(n0), static_cast<uint32_t>(t0), base, &base_why)) return fail(base_why);
  r.skip(base_size);
  const std::vector<uint32_t> sizes = level_sizes(n0, base.edges, t0, static_cast<int>(levels));
  if (sizes.back() >= (1u << 30)) return fail("tile levels too large");
  StepAdjustments adjust(levels);
  std::vector<std::vector<uint64_t>> chunk_sizes(levels);
  for (size_t k = 1; k <= levels; ++k) {
    for (int c = 0; c < 3; ++c)
      if (!r.get(adjust[k - 1][static_cast<size_t>(c)])) return fail("tile truncated inside its tables");
    const uint32_t n = sizes[k] - sizes[k - 1];
    for (uint32_t i = 0; i < (n + kChunkVertices - 1) / kChunkVertices; ++i) {
      uint64_t s = 0;
      if (!r.varint(s) || s > UINT32_MAX) return fail("tile truncated inside its tables");
      chunk_sizes[k - 1].push_back(s);
    }
  }
  const int want = std::clamp(max_level, 0, static_cast<int>(levels));
  // Which levels are there: complete, or partly (the first chunk started).
  int complete = 0, shown = 0;
  {
    size_t pos = r.position();
    for (int k = 1; k <= want; ++k) {
      uint64_t total = 0;
      for (uint64_t s : chunk_sizes[static_cast<size_t>(k - 1)]) total += s;
      if (pos >= bytes.size() && total > 0) break;
      shown = k;
      if (bytes.size() - std::min(pos, bytes.size()) < total) break;
      complete = k;
      pos += total;
    }
  }
  out = {};
  out.mesh = subdivide(base.topology, shown, positions);
  const SemiRegularMesh& mesh = out.mesh;
  out.base_positions.resize(n0);
  for (size_t i = 0; i < n0; ++i) out.base_positions[i] = from_lattice(base.position[i], params);
  out.steps = step_table(params, adjust, shown);
  out.chunks.resize(static_cast<size_t>(shown));
  size_t pos = r.position();
  for (int k = 1; k <= shown; ++k) {
    const ComponentMask mask = mask_of(adjust[static_cast<size_t>(k - 1)], params, k);
    const uint32_t begin = mesh.level_end[static_cast<size_t>(k - 1)], end = mesh.level_end[static_cast<size_t>(k)];
    size_t ci = 0;
    for (uint32_t c0 = begin; c0 < end; c0 += kChunkVertices, ++ci) {
      const uint32_t c1 = std::min(end, c0 + kChunkVertices);
      const uint64_t size = chunk_sizes[static_cast<size_t>(k - 1)][ci];
      const size_t have = pos < bytes.size() ? static_cast<size_t>(std::min<uint64_t>(size, bytes.size() - pos)) : 0;
      TileLayout::Chunk chunk;
      chunk.byte_offset = std::min(pos, bytes.size());
      chunk.bytes = static_cast<uint32_t>(have);
      chunk.complete = have == size;
      chunk.first_vertex = c0;
      chunk.vertices = c1 - c0;
      chunk.mask = mask;
      out.chunks[static_cast<size_t>(k - 1)].push_back(chunk);
      pos += size;
    }
  }
  out.complete_levels = complete;
  out.shown_level = shown;
  return true;
}

bool decode_tile(std::span<const uint8_t> bytes, const CodingParams& params, int max_level, DecodedTile& out, std::string* why) {
  TileLayout layout;
  if (!parse_tile(bytes, params, max_level, layout, why)) return false;
  out = {};
  out.mesh = std::move(layout.mesh);
  SemiRegularMesh& mesh = out.mesh;
  std::vector<QuantizedDetail> q(mesh.parents.size(), QuantizedDetail{0, 0, 0});
  for (size_t kk = 0; kk < layout.chunks.size(); ++kk) {
    const int k = static_cast<int>(kk) + 1;
    const bool codes = layout.codes(k);
    const std::vector<EarlierNeighbours> earlier = codes ? earlier_neighbours(mesh, k) : std::vector<EarlierNeighbours>{};
    for (const TileLayout::Chunk& chunk : layout.chunks[kk]) {
      const auto ctx = contexts(mesh, q, chunk.first_vertex, chunk.first_vertex + chunk.vertices);
      decode_chunk(bytes.subspan(chunk.byte_offset, chunk.bytes), chunk.complete, ctx, chunk.mask,
                   std::span<QuantizedDetail>(q.data() + chunk.first_vertex, chunk.vertices),
                   codes ? std::span<const EarlierNeighbours>(earlier).subspan(chunk.first_vertex - mesh.level_end[kk], chunk.vertices)
                         : std::span<const EarlierNeighbours>());
    }
  }
  out.coefficients = dequantized(mesh, layout.base_positions, q, layout.steps, layout.shown_level, params.quantizer);
  // The mesh is parse_tile()'s, made by subdivide(): its stencils need no layout check.
  const ButterflyWavelet wavelet(mesh, ButterflyWavelet::kUpdateWeight, ButterflyWavelet::Stencils::closed_form_of_subdivide);
  const std::vector<Vec3d> x = wavelet.inverse(out.coefficients, layout.shown_level);
  for (size_t v = 0; v < x.size(); ++v) mesh.positions[v] = Vec3f(x[v]);
  out.complete_levels = layout.complete_levels;
  out.shown_level = layout.shown_level;
  return true;
}

std::vector<Vec3d> positions_at_level(const DecodedTile& tile, int level) {
  const ButterflyWavelet wavelet(tile.mesh);
  return wavelet.inverse(tile.coefficients, std::clamp(level, 0, tile.shown_level));
}

CodingParams at_quality(const CodingParams& reference, int quality) {
  CodingParams p = reference;
  const double f = eighth_octave(quality);
  p.quality = reference.quality + quality;
  p.lattice_step *= f;
  for (auto& s : p.steps)
    for (double& x : s) x = step_at(p.lattice_step, step_exponent(x, reference.lattice_step));
  return p;
}

double lambda_at(double reference_lambda, int quality) { return reference_lambda * eighth_octave(2 * quality); }

std::vector<uint8_t> serialize_params(const CodingParams& p) {
  if (p.steps.size() != static_cast<size_t>(p.levels)) throw std::logic_error("coding parameters: one step triple per level");
  std::vector<uint8_t> out;
  ByteWriter w(out);
  w.varint(static_cast<uint64_t>(p.levels));
  w.svarint(p.quality);
  for (const auto& s : p.steps)
    for (double x : s) {
      const int e = step_exponent(x, p.lattice_step);
      if (step_at(p.lattice_step, e) != x) throw std::logic_error("coding parameters: a step off the lattice step's eighth-octave grid");
      w.svarint(e);
    }
  if (!p.curve_adjust.empty() && p.curve_adjust.size() != p.steps.size()) throw std::logic_error("coding parameters: one curve adjustment triple per level");
  for (int k = 1; k <= p.levels; ++k)
    for (int c = 0; c < 3; ++c) w.put(curve_adjustment(p, k, c));
  // The quantizer byte only when it is not the scalar one (the container also sets
  // kFlagCodecExtension then).
  if (p.quantizer != Quantizer::scalar) w.put(static_cast<uint8_t>(p.quantizer));
  return out;
}

bool parse_params(std::span<const uint8_t> bytes, const Vec3d& origin, double lattice_step, CodingParams& p) {
  if (!(lattice_step > 0) || !std::isfinite(lattice_step) || !std::isfinite(origin.x) || !std::isfinite(origin.y) || !std::isfinite(origin.z))
    return false;
  ByteReader r(bytes);
  uint64_t levels = 0;
  int64_t quality = 0;
  if (!r.varint(levels) || levels > kMaxLevels || !r.svarint(quality)) return false;
  if (quality < -(int64_t{1} << 20) || quality > (int64_t{1} << 20)) return false;
  p.levels = static_cast<int>(levels);
  p.quality = static_cast<int>(quality);
  p.origin = origin;
  p.lattice_step = lattice_step;
  p.steps.assign(levels, {});
  for (auto& s : p.steps)
    for (double& x : s) {
      int64_t e = 0;
      if (!r.svarint(e) || e < -kMaxStepExponent || e > kMaxStepExponent) return false;
      x = step_at(lattice_step, static_cast<int>(e));
      if (!(x > 0) || !std::isfinite(x)) return false;
    }
  p.curve_adjust.assign(levels, {});
  for (auto& a : p.curve_adjust)
    for (int8_t& j : a)
      if (!r.get(j)) return false;
  p.quantizer = Quantizer::scalar;
  if (r.remaining() == 1) {
    uint8_t quantizer = 0;
    if (!r.get(quantizer) || quantizer != static_cast<uint8_t>(Quantizer::lattice)) return false;
    p.quantizer = Quantizer::lattice;
  }
  return r.remaining() == 0;
}

}  // namespace ooc::codec
