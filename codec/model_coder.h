// Coding a whole partitioned model into a container, and decoding one back.
//
//   pass 1  (pool) every patch remeshed, analysed into wavelet coefficients (spilled to a temporary
//           LZ4 blob file, one patch in memory per worker), and its rate-distortion table measured on
//           the model-wide quality grid; three real trial codings per tile correct the table's rate
//           and its distortion (measured on what the decoder will show)
//   choice  one quality for the whole model (every tile's steps scale together, so seams quantize
//           alike on both sides): the coarsest that meets --psnr, or the finest that fits --rate
//   pass 2  (pool) every tile coded at that quality and appended to the container; the index gets the
//           tile tree of the partition, each tile's level ends, errors, checksums and neighbours
//
// Decoding (decode_model) shows each tile at a level (or a byte budget) of its own and keeps the
// seams closed: a seam vertex takes the position both tiles compute at the lower of their two levels,
// and a seam vertex finer than that lies on the coarser side's edge (the midpoint of its parents).
//
// Contracts: deterministic for given options (any thread count); the container is written atomically;
// temporaries are removed on success, error and interruption.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "codec/model_remesh.h"
#include "codec/tile_codec.h"
#include "ooc/container.h"
#include "ooc/progress.h"
#include "partition/partition.h"

namespace ooc::codec {

// The quality grid: steps = reference x 2^(q/8), q in [0, kMaxQuality], the reference lattice step
// the model's diagonal x 2^-24 (q = 0 is far finer than any scan needs).
constexpr int kMaxQuality = 192;
constexpr int kQualityStride = 1;

struct ModelCodeOptions {
  ModelRemeshOptions remesh;
  // Exactly one target: a PSNR of the coded surface against the semi-regular one (dB, 20 log10 of
  // the diagonal over the RMS normal error), or a rate in bits per input vertex (the whole file).
  double psnr = 0;
  double bits_per_vertex = 0;
  int quality = -1;  // >= 0: this grid quality, no target
  Quantizer quantizer = Quantizer::scalar;
  Refit refit = Refit::closed_loop;  // the encoder's closed-loop refit of the details (detail_refit.h)
  std::string temp_dir;
  Progress* progress = nullptr;
};

struct ModelCodeSummary {
  RemeshSummary remesh;
  int quality = 0;
  Quantizer quantizer = Quantizer::scalar;
  Refit refit = Refit::closed_loop;
  double estimated_bits = 0, estimated_psnr = 0;  // of the chosen quality, corrected by the trial codings
  int rate_codings = 0;  // --rate: the real codings of the whole model that chose the quality (their bits are exact)
  uint64_t file_bytes = 0;
  uint64_t tiles = 0;
  std::vector<uint64_t> level_bytes;  // summed over tiles: the bytes of each level
  uint64_t spill_bytes = 0;
  double seconds_pass1 = 0, seconds_pass2 = 0;
};

ModelCodeSummary code_model(const partition::Partition& part, const ModelCodeOptions& options, const std::string& output);

struct DecodeOptions {
  int level = kMaxLevels;       // the level every tile shows (clamped to its levels)
  double byte_fraction = 1.0;   // or: this fraction of each tile's bytes (a prefix, never less than its base)
  // Or, when set: the bytes of each tile's prefix (a viewer's per-tile choice), at least its base.
  std::function<uint64_t(uint32_t tile, const TileEntry& entry)> tile_bytes;
};

struct DecodedModel {
  TriangleMesh mesh;                  // the tiles welded at their seams
  std::vector<int> tile_levels;       // the level each tile shows
  uint64_t bytes_read = 0;
};

// Reads and decodes every tile (in the pool) and welds them. Throws ooc::Error on a corrupt container.
DecodedModel decode_model(const Container& container, const DecodeOptions& options);

// The coding parameters of a container (its index's opaque blob). Throws ooc::Error when corrupt.
CodingParams container_params(const Container& container);

}  // namespace ooc::codec
