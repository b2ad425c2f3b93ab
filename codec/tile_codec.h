// A tile: one patch's semi-regular mesh coded as a progressive stream.
//
//   header   base vertex and triangle counts, levels, the base chunk's size
//   base     the base mesh (base_coder.h): connectivity, corner flags, curve slots, the low-pass base
//            positions as integers on the model's lattice
//   tables   per level: the step adjustment of each interior subband (or "dropped"), the byte size of
//            each chunk
//   levels   level 1 to L: the quantized details of the vertices the level adds, in chunks of
//            kChunkVertices vertices, each coded alone (coefficient_coder.h)
//
// Quantization: a deadzone scalar quantizer per subband (level x component x curve/interior). Interior
// subbands scale the model's step for their level and component by 2^(j/8) for the j the Lagrangian
// allocation chooses (the j minimising D + lambda R, D the weighted squared error, R the estimated
// bits), or drop the subband; curve subbands take the model's adjustment (CodingParams::curve_adjust,
// the same in every tile), so the two patches of a seam quantize its coefficients alike. The weights account for the synthesis gain of each level and component (the lifting
// scheme is not orthogonal; tangential components hardly move the surface).
//
// Progressive decoding: the bytes up to the end of the tables decode the base mesh (level 0); each
// further level's chunks add that level; a stream cut inside a level decodes the chunks (and chunk
// prefixes) that are there, the missing details being zero.
//
// Contracts: encode and decode are deterministic and pure; decode_tile() never reads outside its
// input, accepts any prefix of a tile, and reports corrupt input instead of crashing.
#pragma once

#include <array>
#include <cstdint>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "codec/base_coder.h"
#include "codec/coefficient_coder.h"
#include "codec/remesher.h"
#include "codec/subdivision.h"
#include "codec/wavelet.h"

namespace ooc::codec {

constexpr uint32_t kChunkVertices = 16384;
constexpr int kMaxLevels = 10;
constexpr int8_t kDropped = -128;

// How the interior details are quantized (quantizer.h): per component by the deadzone scalar
// quantizer, or, where a level codes all three components, per vertex on the BCC lattice. Seam
// (curve) vertices always use the scalar quantizer. The rate model and the allocation assume the
// scalar quantizer for both (the lattice option changes the rate only by its granular gain).
enum class Quantizer : uint8_t { scalar = 0, lattice = 1 };

// Model-wide coding parameters (the container's header holds them).
struct CodingParams {
  int levels = 0;
  int quality = 0;                           // informative: the quality index the steps come from
  Vec3d origin{};
  double lattice_step = 1;                   // of the base positions
  std::vector<std::array<double, 3>> steps;  // [k - 1][component]: the step of level k's subbands
  // [k - 1][component]: the curve subbands' step adjustment (x 2^(j/8), or kDropped), one for the whole
  // model so that the two tiles of a seam quantize its coefficients alike; empty: all 0.
  std::vector<std::array<int8_t, 3>> curve_adjust;
  Quantizer quantizer = Quantizer::scalar;
};

// What the encoder keeps of a patch between the analysis and the coding: the base in the decoder's
// numbering and the wavelet coefficients in the subdivision's order.
struct TileCoefficients {
  BaseTopology topology;
  std::vector<Vec3d> base;                  // low-pass base positions
  std::vector<std::vector<Vec3f>> details;  // per level (normal, tangent, tangent)
  std::vector<uint8_t> on_curve;            // per vertex of levels >= 1, in level order
  std::vector<uint32_t> level_end;
  double area = 0;                          // of the finest level

  void serialize(std::vector<uint8_t>& out) const;
  static bool deserialize(std::span<const uint8_t> in, TileCoefficients& out);
};

// The patch's mesh (uniform levels) renumbered for the decoder and transformed. `slot_of_curve` maps
// the mesh's curve ids to the tile's curve slots.
TileCoefficients analyse_patch(const SemiRegularMesh& mesh, const std::vector<int32_t>& slot_of_curve);

struct RatePoint {
  double bits = 0;        // estimated stream bits
  double distortion = 0;  // estimated integral of the squared normal error over the surface
};

using StepAdjustments = std::vector<std::array<int8_t, 3>>;  // [k - 1][component] of the interior subbands

// Per vertex of level k >= 1 (in order from level_end[k - 1]): its neighbours among the level's new
// vertices (those sharing a level-k triangle whose three corners are new: a split triangle's middle one)
// that its chunk codes before it, as indices into the chunk (coefficient_coder.h's contexts). `mesh`
// has faces up to level k (subdivide()'s numbering, which encoder and decoders share).
void earlier_neighbours(const SemiRegularMesh& mesh, int k, std::span<EarlierNeighbours> out);  // out: the level's size
std::vector<EarlierNeighbours> earlier_neighbours(const SemiRegularMesh& mesh, int k);

// The rate-distortion model of a tile: every subband's operational curve on the step grid (computed
// once), from which the allocation at any quality and slope is a table lookup.
class TileRateModel {
 public:
  // `reference`: the model's parameters at quality 0.
  TileRateModel(const TileCoefficients& tile, const CodingParams& reference);
  // How an estimate takes the curve subbands: at the model's step (adjustment 0, as encode_tile() with
  // parameters of no curve adjustments codes them), or at the tile's own interior adjustment, which
  // the model's (the median over the tiles, model_coder.cpp) approximates.
  enum class CurveEstimate { model_step, like_interior };
  // The allocation at `quality` (steps = reference x 2^(quality/8)) and slope `lambda`: each interior
  // subband's adjustment minimising D + lambda R (or dropping it), and the tile's estimated cost.
  RatePoint estimate(int quality, double lambda, StepAdjustments* adjust = nullptr, CurveEstimate curve = CurveEstimate::model_step) const;

 private:
  // One subband's estimated bits and (unweighted) squared error on the grid reference x 2^(m/8),
  // m in [lo, lo + size).
  struct Curve {
    int lo = 0;
    std::vector<double> bits, dist;
    double energy = 0;  // the error when every coefficient quantizes to zero
    size_t count = 0;
    void at(int m, double& b, double& d) const;
  };
  static Curve measure(std::vector<double> magnitudes, double reference);
  std::vector<std::array<std::array<Curve, 2>, 3>> curves_;  // [k - 1][component][curve]
  std::vector<std::array<std::array<double, 2>, 3>> weight_;             // allocation_weight()
  std::vector<std::array<std::array<double, 2>, 3>> distortion_weight_;  // subband_weight(): the estimate's
  double base_bits0_ = 0, base_bits64_ = 0, base_connectivity_ = 0, base_weight_ = 0, lattice0_ = 0;
  uint32_t base_vertices_ = 0;
  double overhead_bits_ = 0;
};

struct EncodedTile {
  std::vector<uint8_t> bytes;
  std::vector<uint32_t> level_end;    // [k]: stream bytes that decode levels 0..k
  std::vector<float> level_error;     // [k]: largest vertex displacement from level k (finer vertices on its flat triangles) to the finest decoded level, at least level k + 1's
  uint32_t base_vertices = 0;
  uint32_t base_triangles = 0;       // each level has 4x the triangles of the one before
};

// Whether the encoder refits the details in closed loop (detail_refit.h) or codes them as the forward
// transform gave them (open loop). The decoders are the same either way.
enum class Refit { closed_loop, open_loop };

// Codes a tile with the model's parameters at some quality and the interior step adjustments the
// allocation chose. `with_errors` computes level_error (inverse transforms; trial codings skip it).
EncodedTile encode_tile(const TileCoefficients& tile, const CodingParams& params, const StepAdjustments& adjust, bool with_errors = true,
                        Refit refit = Refit::closed_loop);

// encode_tile() for several codings of one tile (the model coder's trials): the subdivision, the
// transform's tables and the surface the closed-loop refit aims at are built once. Keeps a reference to
// `tile`, which must outlive it; neither copied nor moved (its transform refers to its mesh).
class TileEncoder {
 public:
  explicit TileEncoder(const TileCoefficients& tile, Refit refit = Refit::closed_loop);
  TileEncoder(const TileEncoder&) = delete;
  TileEncoder& operator=(const TileEncoder&) = delete;
  // `distortion` (optional): what the coding's decoder will show, measured as RatePoint::distortion
  // estimates it: the integral of the squared normal error over the finest level's surface, the error
  // of each triangle's corners (decoded against the tile's own, along the triangle's normal)
  // interpolated linearly across it. The closed-loop refit makes this less than the open-loop
  // estimate, and the quantization noise of fine steps, uncorrelated from vertex to vertex, averages
  // down inside the triangles; the model coder corrects its estimates with it.
  EncodedTile encode(const CodingParams& params, const StepAdjustments& adjust, bool with_errors = true, double* distortion = nullptr) const;

 private:
  const TileCoefficients& tile_;
  Refit refit_;
  SemiRegularMesh mesh_;
  ButterflyWavelet wavelet_;
  WaveletCoefficients open_loop_;  // the tile's coefficients in double
  std::vector<Vec3d> target_;      // the surface they describe: the finest level's vertices
  std::vector<std::vector<EarlierNeighbours>> earlier_;  // [k - 1]: earlier_neighbours(mesh_, k)
  // Per finest triangle, its unit normal times sqrt(its area / 6): built on the first coding that
  // measures its distortion (the trial codings; the final coding of pass 2 does not ask).
  const std::vector<Vec3d>& error_axes() const;
  mutable std::once_flag error_axes_once_;
  mutable std::vector<Vec3d> error_axis_;
};
// The same with the allocation at slope `lambda` for `params` taken as quality 0 (tests).
EncodedTile encode_tile(const TileCoefficients& tile, const CodingParams& params, double lambda);

struct DecodedTile {
  SemiRegularMesh mesh;        // topology up to `shown_level`; positions of its vertices
  WaveletCoefficients coefficients;  // dequantized, up to `shown_level`
  int complete_levels = 0;     // levels whose every chunk was in the input
  int shown_level = 0;         // complete_levels, or one more when a level was partly present
};

// A tile's stream parsed up to the coefficients: what every decoder (decode_tile, the batch decoders
// of kernels/) needs before entropy decoding.
struct TileLayout {
  SemiRegularMesh mesh;                  // subdivide(base, shown_level, positions): positions zero or empty
  std::vector<Vec3d> base_positions;     // the base's lattice positions
  std::vector<std::array<std::array<double, 3>, 2>> steps;  // [k - 1][curve][component]; 0: dropped subband
  struct Chunk {
    size_t byte_offset = 0;              // in the tile's bytes
    uint32_t bytes = 0;                  // present (a prefix of the chunk when !complete)
    bool complete = false;
    uint32_t first_vertex = 0, vertices = 0;
    ComponentMask mask;
  };
  std::vector<std::vector<Chunk>> chunks;  // [k - 1], k = 1..shown_level
  int complete_levels = 0, shown_level = 0;
  // Whether level k's chunks code any symbol (a level whose subbands are all dropped needs no contexts).
  bool codes(int k) const;
};
bool parse_tile(std::span<const uint8_t> bytes, const CodingParams& params, int max_level, TileLayout& out, std::string* why,
                Positions positions = Positions::zero);

// Decodes a tile (or a prefix of one) up to `max_level` (clamped to the tile's levels).
bool decode_tile(std::span<const uint8_t> bytes, const CodingParams& params, int max_level, DecodedTile& out, std::string* why);

// The positions of a decoded tile's vertices up to `level` (<= shown_level) with only the details of
// levels <= `level` (what a neighbour decoding that level computes for the shared seam vertices).
std::vector<Vec3d> positions_at_level(const DecodedTile& tile, int level);

// Steps of a model for slope lambda: every level's step from the high-rate equal-slope rule with the
// weights below, `vertex_area[k]` the mean surface area per vertex at level k, rounded to the nearest
// lattice_step x 2^(e/8) for an integer e (what the container stores).
CodingParams coding_params(const Box3& box, int levels, double lambda, const std::vector<double>& vertex_area);
// `reference` at `quality`: every step times 2^(quality/8) (exactly reproducible).
CodingParams at_quality(const CodingParams& reference, int quality);
// The slope that goes with a quality: lambda scales as the square of the steps.
double lambda_at(double reference_lambda, int quality);

// The model's parameters as the container's index holds them: levels, quality and each step's e (see
// coding_params()); the lattice's origin and step are in the container's header, which passes them to
// parse_params(). false: corrupt or out of range.
constexpr int kMaxStepExponent = 2048;
std::vector<uint8_t> serialize_params(const CodingParams& params);
bool parse_params(std::span<const uint8_t> bytes, const Vec3d& lattice_origin, double lattice_step, CodingParams& params);

// The distortion weight of one unit of squared error in subband (level k of L, component c): the
// open-loop surface error, which TileRateModel's estimated distortion sums (the model coder corrects
// that sum with measured trial codings).
double subband_weight(int k, int levels, int component, double vertex_area);
// The bit allocation's weight of the same subband (k = 0: the base), which coding_params() turns into
// steps and TileRateModel trades against rate: the closed loop makes coarse levels weigh less (up to 4
// levels; deeper hierarchies use subband_weight()).
double allocation_weight(int k, int levels, int component, double vertex_area);

}  // namespace ooc::codec
