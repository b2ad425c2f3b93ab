#include "codec/model_coder.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <filesystem>
#include <mutex>
#include <optional>

#include "ooc/bytes.h"
#include "ooc/error.h"
#include "ooc/io.h"
#include "ooc/spill.h"

namespace ooc::codec {

namespace {

constexpr int kGridSize = kMaxQuality / kQualityStride + 1;
constexpr double kPageChecksumShare = 1.0 + 4.0 / kPageBytes;  // the tile data's bytes with their pages' checksums
constexpr int kReferenceLatticeExponent = -24;
// --rate: the most real codings of the whole model that search for a finer quality than the estimate's.
constexpr int kRateCodings = 6;
// The qualities of the real trial codings that correct each tile's estimated rate and distortion (the
// useful range, 60 to 85 dB, lies between the first and the last; between them the corrections are
// interpolated linearly, beyond them held).
constexpr std::array<int, 3> kTrialQualities = {96, 116, 136};

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// What pass 1 keeps of a tile.
struct TileRecord {
  BlobFile::Handle spill;
  Box3 box;                              // of its finest remeshed surface
  std::vector<uint32_t> neighbours;      // per curve slot
  std::array<float, kGridSize> bits{};   // corrected estimate on the grid
  std::array<float, kGridSize> dist{};
  std::vector<StepAdjustments> adjust;   // the allocation at each grid quality
  bool present = false;
};

struct ReferenceModel {
  CodingParams params;
  double lambda = 0;
};

ReferenceModel reference_model(const partition::Partition& part, const ModelRemeshOptions& options, const Box3& box) {
  const double h = base_edge_for(part, options);
  std::vector<double> vertex_area;
  for (int k = 0; k <= options.levels; ++k) vertex_area.push_back(std::sqrt(3.0) / 2.0 * h * h / std::pow(4.0, k));
  const double lattice = std::ldexp(std::max(box.diagonal(), 1e-30), kReferenceLatticeExponent);
  // coding_params() turns lambda into steps as sqrt(6 lambda / (w ln 2)); invert it for the lattice.
  const double w0 = allocation_weight(0, options.levels, 0, vertex_area[0]);
  ReferenceModel r;
  r.lambda = lattice * lattice * w0 * std::log(2.0) / 6.0;
  r.params = coding_params(box, options.levels, r.lambda, vertex_area);
  return r;
}

// The slot of each of a patch's curves: the index of its seam in the patch's seam list, or one past
// them for the input boundary; and the tile across each slot.
void slots_of(const partition::Partition& part, uint32_t patch, const PatchRemesh& r, std::vector<int32_t>& slot_of_curve,
              std::vector<uint32_t>& neighbours) {
  const partition::PatchInfo& info = part.patches()[patch];
  std::map<uint32_t, int32_t> slot_of_seam;
  neighbours.clear();
  for (uint32_t s : info.seams) {
    slot_of_seam[s] = static_cast<int32_t>(neighbours.size());
    const partition::Seam& seam = part.seams()[s];
    neighbours.push_back(seam.patches[0] == patch ? seam.patches[1] : seam.patches[0]);
  }
  const auto boundary_slot = static_cast<int32_t>(neighbours.size());
  neighbours.push_back(kNoTile);
  slot_of_curve.clear();
  for (uint32_t seam : r.seam_of_curve) {
    const auto it = slot_of_seam.find(seam);
    slot_of_curve.push_back(seam == UINT32_MAX || it == slot_of_seam.end() ? boundary_slot : it->second);
  }
}

// The estimated PSNR against the semi-regular surface at grid index i, from the tiles' corrected distortions.
double estimated_psnr(const std::vector<TileRecord>& tiles, double area, double diagonal, int i) {
  double dist = 0;
  for (const TileRecord& t : tiles) dist += t.dist[static_cast<size_t>(i)];
  const double mse = dist / std::max(area, 1e-300);
  return mse > 0 ? 10.0 * std::log10(diagonal * diagonal / mse) : 999.0;
}

int choose_quality(const std::vector<TileRecord>& tiles, const ModelCodeOptions& options, double area, double diagonal,
                   uint64_t input_vertices, double overhead_bits, double& bits_out, double& psnr_out) {
  std::array<double, kGridSize> bits{};
  for (const TileRecord& t : tiles)
    for (int i = 0; i < kGridSize; ++i) bits[static_cast<size_t>(i)] += t.bits[static_cast<size_t>(i)];
  auto psnr = [&](int i) { return estimated_psnr(tiles, area, diagonal, i); };
  int chosen = 0;
  if (options.quality >= 0) {
    chosen = std::min(options.quality, kMaxQuality) / kQualityStride;
  } else if (options.psnr > 0) {
    // The coarsest quality whose estimated PSNR still meets the target.
    for (int i = 0; i < kGridSize; ++i)
      if (psnr(i) >= options.psnr) chosen = i;
  } else {
    // The finest quality whose file fits the rate.
    const double budget = options.bits_per_vertex * double(input_vertices);
    chosen = kGridSize - 1;
    for (int i = kGridSize - 1; i >= 0; --i)
      if (bits[static_cast<size_t>(i)] * kPageChecksumShare + overhead_bits <= budget) chosen = i;
  }
  bits_out = bits[static_cast<size_t>(chosen)] * kPageChecksumShare + overhead_bits;
  psnr_out = psnr(chosen);
  return chosen * kQualityStride;
}

// The model's curve subband adjustments: per level and component the median of the tiles' interior
// adjustments at grid index `grid` (a level's curve and interior coefficients have alike statistics,
// and one value must serve every tile so that the two sides of a seam quantize alike; kDropped sorts
// last, so a subband most tiles drop is dropped on the curves too).
StepAdjustments curve_adjustments(const std::vector<TileRecord>& tiles, size_t grid, int levels) {
  StepAdjustments out(static_cast<size_t>(levels), {0, 0, 0});
  std::vector<int> js;
  for (size_t k = 0; k < out.size(); ++k)
    for (size_t c = 0; c < 3; ++c) {
      js.clear();
      for (const TileRecord& t : tiles)
        if (t.present && grid < t.adjust.size() && k < t.adjust[grid].size()) {
          const int8_t j = t.adjust[grid][k][c];
          js.push_back(j == kDropped ? INT32_MAX : j);
        }
      if (js.empty()) continue;
      std::nth_element(js.begin(), js.begin() + static_cast<std::ptrdiff_t>((js.size() - 1) / 2), js.end());
      const int median = js[(js.size() - 1) / 2];
      out[k][c] = median == INT32_MAX ? kDropped : static_cast<int8_t>(median);
    }
  return out;
}

// A tile's coding, spilled between --rate's search and pass 2 (a temporary file of this build).
std::vector<uint8_t> serialize_coded(const EncodedTile& t) {
  std::vector<uint8_t> out;
  ByteWriter w(out);
  w.varint(t.bytes.size());
  w.bytes(t.bytes);
  w.varint(t.level_end.size());
  for (uint32_t e : t.level_end) w.put(e);
  w.varint(t.level_error.size());
  for (float e : t.level_error) w.put(e);
  w.put(t.base_vertices);
  w.put(t.base_triangles);
  return out;
}

bool deserialize_coded(std::span<const uint8_t> in, EncodedTile& t) {
  ByteReader r(in);
  uint64_t n = 0;
  if (!r.varint(n) || n > r.remaining()) return false;
  const std::span<const uint8_t> stream = r.rest().first(n);
  t.bytes.assign(stream.begin(), stream.end());
  r.skip(n);
  if (!r.varint(n) || n > r.remaining() / 4) return false;
  t.level_end.resize(n);
  for (uint32_t& e : t.level_end) r.get(e);
  if (!r.varint(n) || n > r.remaining() / 4) return false;
  t.level_error.resize(n);
  for (float& e : t.level_error) r.get(e);
  r.get(t.base_vertices);
  r.get(t.base_triangles);
  return r.ok() && r.remaining() == 0;
}

// A tile's index entry from its coding. Its box holds every level's surface: the finest, grown by the
// largest level error.
TileEntry entry_for(const EncodedTile& coded, const TileRecord& record) {
  TileEntry e;
  e.level_end = coded.level_end;
  e.level_error = coded.level_error;
  for (size_t k = 0; k < e.level_end.size(); ++k) e.level_triangles.push_back(uint64_t{coded.base_triangles} << (2 * k));
  e.neighbours = record.neighbours;
  e.box = record.box;
  double grow = 0;
  for (float x : e.level_error) grow = std::max(grow, double(x));
  e.box.lo = e.box.lo - Vec3d(grow, grow, grow);
  e.box.hi = e.box.hi + Vec3d(grow, grow, grow);
  return e;
}

// The container's index for tiles with these entries: the partition's tree with boxes that hold their
// tiles' boxes, simplified.
ContainerIndex model_index(const partition::Partition& part, const CodingParams& params, const Box3& box, std::vector<TileEntry> entries) {
  ContainerIndex index;
  index.input_vertices = part.stats().input_vertices;
  index.input_triangles = part.stats().input_triangles;
  index.codec_params = serialize_params(params);
  if (params.quantizer != Quantizer::scalar) index.flags |= kFlagCodecExtension;
  index.lattice_origin = params.origin;
  index.lattice_step = params.lattice_step;
  const auto& tree = part.tree();
  index.tree.resize(tree.size());
  // Children before parents: an explicit post-order walk from the root.
  std::vector<std::pair<uint32_t, bool>> stack;
  if (!tree.empty()) stack.push_back({0, false});
  while (!stack.empty()) {
    auto [node, expanded] = stack.back();
    stack.pop_back();
    if (!expanded) {
      stack.push_back({node, true});
      for (uint32_t c : tree[node].children) stack.push_back({c, false});
      continue;
    }
    TreeEntry& e = index.tree[node];
    e.children = tree[node].children;
    e.tiles = tree[node].patches;
    for (uint32_t c : e.children) e.box.add(index.tree[c].box);
    for (uint32_t t : e.tiles) e.box.add(entries[t].box);
  }
  index.box = index.tree.empty() ? box : index.tree[0].box;
  index.tree = simplified_tree(index.tree);
  index.tiles = std::move(entries);
  return index;
}

}  // namespace

CodingParams container_params(const Container& container) {
  CodingParams p;
  if (!parse_params(container.index().codec_params, container.index().lattice_origin, container.index().lattice_step, p))
    fail(ErrorKind::corrupt, container.path() + ": index: the coding parameters are corrupt");
  if (p.quantizer != Quantizer::scalar && !(container.index().flags & kFlagCodecExtension))
    fail(ErrorKind::corrupt, container.path() + ": index: the coding parameters name the lattice quantizer but the header lacks its flag");
  return p;
}

ModelCodeSummary code_model(const partition::Partition& part, const ModelCodeOptions& options, const std::string& output) {
  if (options.remesh.adaptive > 0)
    fail(ErrorKind::unsupported, "--adaptive meshes cannot be coded yet (use --stop-after remesh to remesh adaptively)");
  if (options.remesh.levels > kMaxLevels) fail(ErrorKind::invalid_argument, "--levels: at most " + std::to_string(kMaxLevels));
  const int targets = (options.psnr > 0) + (options.bits_per_vertex > 0) + (options.quality >= 0);
  if (targets != 1) fail(ErrorKind::invalid_argument, "give exactly one of --psnr, --rate and --quality");
  ModelCodeSummary summary;
  const auto& infos = part.patches();
  const auto n = static_cast<uint32_t>(infos.size());
  Box3 box;
  double area = 0;
  for (const auto& info : infos) {
    box.add(info.box);
    area += info.area;
  }
  ReferenceModel reference = reference_model(part, options.remesh, box);
  reference.params.quantizer = options.quantizer;

  // Pass 1: remesh, analyse, spill, measure.
  TempDir work(options.temp_dir.empty() ? std::string(".") : options.temp_dir, "ooc-code");
  BlobFile spill(work.file("coefficients.lz4"));
  std::vector<TileRecord> tiles(n);
  std::mutex record_mutex;
  const auto t1 = std::chrono::steady_clock::now();
  if (options.progress) options.progress->stage("code 1/2", n, "patches");
  summary.remesh = remesh_patches(part, options.remesh, [&](uint32_t p, PatchRemesh&& r) {
    throw_if_interrupted();
    TileRecord rec;
    std::vector<int32_t> slot_of_curve;
    slots_of(part, p, r, slot_of_curve, rec.neighbours);
    for (const Vec3f& q : r.result.mesh.positions) rec.box.add(q);
    const TileCoefficients tile = analyse_patch(r.result.mesh, slot_of_curve);
    r = PatchRemesh{};  // the remeshed patch is no longer needed
    // The steps of one patch run side by side: with few patches per core, the last ones would
    // otherwise leave cores idle.
    std::optional<TileRateModel> rate_model;
    std::optional<TileEncoder> encoder;  // the trial codings share its tables
    tbb::parallel_invoke(
        [&] {
          std::vector<uint8_t> bytes;
          tile.serialize(bytes);
          rec.spill = spill.append(bytes.data(), bytes.size());
        },
        [&] { rate_model.emplace(tile, reference.params); }, [&] { encoder.emplace(tile, options.refit); });
    const TileRateModel& model = *rate_model;
    // Real codings correct the estimated rate and distortion (ratios, interpolated in the quality): the
    // distortion the decoder will show is measured (TileEncoder::encode); the closed-loop refit and the
    // averaging of uncorrelated quantization noise inside the triangles make it 2-3x less than the
    // open-loop estimate at 70-75 dB (BENCHMARKS.md, "A --psnr that lands on its target").
    struct Ratio {
      double bits = 1, distortion = 1;
    };
    auto real_ratio = [&](int q) {
      StepAdjustments adjust;
      const RatePoint e = model.estimate(q, lambda_at(reference.lambda, q), &adjust);
      double distortion = 0;
      const EncodedTile coded = encoder->encode(at_quality(reference.params, q), adjust, false, &distortion);
      Ratio ratio;
      if (e.bits > 0) ratio.bits = 8.0 * double(coded.bytes.size()) / e.bits;
      if (e.distortion > 0 && distortion > 0) ratio.distortion = distortion / e.distortion;
      return ratio;
    };
    std::array<Ratio, kTrialQualities.size()> trial;
    tbb::parallel_for(size_t{0}, trial.size(), [&](size_t j) { trial[j] = real_ratio(kTrialQualities[j]); });
    auto corrected = [&](int q) {
      if (q <= kTrialQualities.front()) return trial.front();
      for (size_t j = 1; j < trial.size(); ++j)
        if (q <= kTrialQualities[j]) {
          const double f = double(q - kTrialQualities[j - 1]) / double(kTrialQualities[j] - kTrialQualities[j - 1]);
          return Ratio{trial[j - 1].bits + (trial[j].bits - trial[j - 1].bits) * f,
                       trial[j - 1].distortion + (trial[j].distortion - trial[j - 1].distortion) * f};
        }
      return trial.back();
    };
    for (int i = 0; i < kGridSize; ++i) {
      const int q = i * kQualityStride;
      // The trial codings' ratios correct the estimate with the seams' subbands as the model will
      // code them (about the tile's own interior adjustments: curve_adjustments() below).
      StepAdjustments adjust;
      const RatePoint e = model.estimate(q, lambda_at(reference.lambda, q), &adjust, TileRateModel::CurveEstimate::like_interior);
      rec.adjust.push_back(std::move(adjust));
      const Ratio ratio = corrected(q);
      rec.bits[static_cast<size_t>(i)] = static_cast<float>(e.bits * ratio.bits);
      rec.dist[static_cast<size_t>(i)] = static_cast<float>(e.distortion * ratio.distortion);
    }
    rec.present = true;
    std::lock_guard lock(record_mutex);
    const bool again = tiles[p].present;
    tiles[p] = std::move(rec);
    if (options.progress && !again) options.progress->advance(1);
  });
  if (options.progress) options.progress->end_stage();
  summary.seconds_pass1 = seconds_since(t1);
  summary.spill_bytes = spill.compressed_bytes();

  // The quality for the whole model. The header, the index and the tree cost about this much (fitted
  // on container 6.0 files of 2 to 20 tiles within 10 bytes), plus a 4-byte checksum per 512-byte page
  // of tile data (choose_quality()).
  const double overhead_bits = 8.0 * (168 + 64 + 30.0 * n + 16.0 * part.tree().size());
  summary.quantizer = options.quantizer;
  summary.refit = options.refit;
  summary.quality = choose_quality(tiles, options, area, box.diagonal(), part.stats().input_vertices, overhead_bits,
                                   summary.estimated_bits, summary.estimated_psnr);
  auto params_at = [&](int grid) {
    CodingParams p = at_quality(reference.params, grid * kQualityStride);
    p.curve_adjust = curve_adjustments(tiles, static_cast<size_t>(grid), options.remesh.levels);
    return p;
  };
  auto read_tile = [&](uint32_t id) {
    std::vector<uint8_t> bytes;
    spill.read(tiles[id].spill, bytes);
    TileCoefficients tile;
    if (!TileCoefficients::deserialize(bytes, tile))
      fail(ErrorKind::corrupt, work.path() + ": spilled coefficients of tile " + std::to_string(id) + " are corrupt");
    return tile;
  };
  const auto t2 = std::chrono::steady_clock::now();  // pass 2, with --rate's search
  // --rate's codings at the chosen quality, which pass 2 then writes instead of coding them again.
  struct RateCoding {
    int grid = -1;
    std::unique_ptr<BlobFile> blob;
    std::vector<BlobFile::Handle> tiles;
    uint64_t file_bytes = 0;
  } rate_coding;
  if (options.bits_per_vertex > 0) {
    // --rate: the estimate's quality is where a search by real codings starts. Each step codes every
    // tile as pass 2 would (its level errors too: they grow the boxes, whose codes' sizes depend on
    // them), spills the codings and counts the whole file as the writer will lay it out, so that the
    // file lands at the finest quality whose file fits the budget rather than an estimate's error below
    // it (BENCHMARKS.md, "--rate from real codings"); pass 2 writes the chosen step's codings.
    const double budget = options.bits_per_vertex * double(part.stats().input_vertices) / 8.0;
    // Codes every tile at a grid quality into `into`, with the bytes of the file they make.
    auto code_all = [&](int grid, RateCoding& into) {
      const CodingParams p = params_at(grid);
      into.grid = grid;
      into.blob = std::make_unique<BlobFile>(work.file("rate-" + std::to_string(grid) + ".lz4"));
      into.tiles.assign(n, {});
      std::vector<TileEntry> sized(n);
      tbb::parallel_for(uint32_t{0}, n, [&](uint32_t id) {
        throw_if_interrupted();
        const EncodedTile coded = encode_tile(read_tile(id), p, tiles[id].adjust[static_cast<size_t>(grid)], true, options.refit);
        const std::vector<uint8_t> bytes = serialize_coded(coded);
        into.tiles[id] = into.blob->append(bytes.data(), bytes.size());
        sized[id] = entry_for(coded, tiles[id]);
      });
      uint64_t data = 0;
      for (const TileEntry& e : sized) data += e.bytes();
      ContainerIndex index = model_index(part, p, box, std::move(sized));
      index.page_checksum.assign((data + kPageBytes - 1) / kPageBytes, 0);
      into.file_bytes = kHeaderBytes + data + serialize_index(index).size();
      ++summary.rate_codings;
    };
    code_all(summary.quality / kQualityStride, rate_coding);
    if (double(rate_coding.file_bytes) > budget) {
      // Coarser until it fits (or the grid ends).
      while (double(rate_coding.file_bytes) > budget && rate_coding.grid + 1 < kGridSize) code_all(rate_coding.grid + 1, rate_coding);
    } else {
      // Finer while it fits; the estimate is rarely more than a step or two off.
      while (rate_coding.grid > 0 && summary.rate_codings < kRateCodings) {
        RateCoding finer;
        code_all(rate_coding.grid - 1, finer);
        if (double(finer.file_bytes) > budget) break;
        rate_coding = std::move(finer);
      }
    }
    const int grid = rate_coding.grid;
    summary.estimated_bits = 8.0 * double(rate_coding.file_bytes);
    summary.quality = grid * kQualityStride;
    summary.estimated_psnr = estimated_psnr(tiles, area, box.diagonal(), grid);
  }
  CodingParams params = params_at(summary.quality / kQualityStride);

  // Pass 2: code every tile at that quality, in order (the file is the same for any thread count).
  ContainerWriter writer(output);
  summary.level_bytes.assign(static_cast<size_t>(options.remesh.levels) + 1, 0);
  if (options.progress) options.progress->stage("code 2/2", n, "tiles");
  struct Coded {
    uint32_t id = 0;
    EncodedTile tile;
  };
  std::vector<TileEntry> entries(n);
  uint32_t next = 0;
  const size_t tokens = 2 * static_cast<size_t>(tbb::this_task_arena::max_concurrency());
  tbb::parallel_pipeline(
      tokens,
      tbb::make_filter<void, uint32_t>(tbb::filter_mode::serial_in_order,
                                       [&](tbb::flow_control& fc) -> uint32_t {
                                         if (next >= n) {
                                           fc.stop();
                                           return 0;
                                         }
                                         return next++;
                                       }) &
          tbb::make_filter<uint32_t, Coded>(tbb::filter_mode::parallel,
                                            [&](uint32_t id) {
                                              throw_if_interrupted();
                                              if (rate_coding.blob) {
                                                std::vector<uint8_t> bytes;
                                                rate_coding.blob->read(rate_coding.tiles[id], bytes);
                                                Coded c{id, {}};
                                                if (!deserialize_coded(bytes, c.tile))
                                                  fail(ErrorKind::corrupt, work.path() + ": the spilled coding of tile " + std::to_string(id) + " is corrupt");
                                                return c;
                                              }
                                              const TileCoefficients tile = read_tile(id);
                                              const StepAdjustments& adjust = tiles[id].adjust[static_cast<size_t>(summary.quality / kQualityStride)];
                                              return Coded{id, encode_tile(tile, params, adjust, true, options.refit)};
                                            }) &
          tbb::make_filter<Coded, void>(tbb::filter_mode::serial_in_order, [&](Coded c) {
            TileEntry e = entry_for(c.tile, tiles[c.id]);
            entries[c.id] = e;
            uint32_t begin = 0;
            for (size_t k = 0; k < e.level_end.size(); ++k) {
              summary.level_bytes[k] += e.level_end[k] - begin;
              begin = e.level_end[k];
            }
            writer.add_tile(c.id, c.tile.bytes, std::move(e));
            if (options.progress) options.progress->advance(1);
          }));
  if (options.progress) options.progress->end_stage();

  // The index (the writer puts the entries it was given in place of these).
  ContainerIndex index = model_index(part, params, box, std::move(entries));
  writer.finish(std::move(index));
  summary.seconds_pass2 = seconds_since(t2);
  summary.tiles = n;
  summary.file_bytes = static_cast<uint64_t>(std::filesystem::file_size(output));
  return summary;
}

DecodedModel decode_model(const Container& container, const DecodeOptions& options) {
  const CodingParams params = container_params(container);
  const auto& entries = container.index().tiles;
  const auto n = static_cast<uint32_t>(entries.size());
  std::vector<DecodedTile> decoded(n);
  std::atomic<uint64_t> bytes_read{0};
  tbb::parallel_for(uint32_t{0}, n, [&](uint32_t t) {
    throw_if_interrupted();
    const TileEntry& e = entries[t];
    // A prefix holds at least the base: nothing shows without it.
    const uint64_t wanted = options.tile_bytes ? options.tile_bytes(t, e)
                                               : static_cast<uint64_t>(std::ceil(std::max(0.0, options.byte_fraction) * double(e.bytes())));
    const bool prefix = options.tile_bytes || options.byte_fraction < 1.0;
    std::vector<uint8_t> bytes = prefix ? container.read_prefix(t, std::max<uint64_t>(e.level_end[0], wanted)) : container.read_levels(t, options.level);
    bytes_read += bytes.size();
    std::string why;
    if (!decode_tile(bytes, params, options.level, decoded[t], &why))
      fail(ErrorKind::corrupt, container.path() + ": tile " + std::to_string(t) + " (file offset " + std::to_string(e.level_offset[0]) + "): " + why);
  });
  // Seams: each tile's curve vertices at the level both sides have complete.
  tbb::parallel_for(uint32_t{0}, n, [&](uint32_t t) {
    DecodedTile& d = decoded[t];
    SemiRegularMesh& m = d.mesh;
    const TileEntry& e = entries[t];
    const auto vertices = static_cast<uint32_t>(m.positions.size());
    std::map<int, std::vector<Vec3d>> at_level;
    int level = 0;
    for (uint32_t v = 0; v < vertices; ++v) {
      while (v >= m.level_end[static_cast<size_t>(level)]) ++level;
      const int32_t slot = m.curve[v];
      if (slot < 0) continue;
      const uint32_t other = static_cast<size_t>(slot) < e.neighbours.size() ? e.neighbours[static_cast<size_t>(slot)] : kNoTile;
      if (other == kNoTile || other >= n) continue;  // the input's boundary: nothing to match
      const int seam_level = std::min(d.complete_levels, decoded[other].complete_levels);
      if (seam_level >= d.shown_level) continue;
      if (level <= seam_level) {
        auto it = at_level.find(seam_level);
        if (it == at_level.end()) it = at_level.emplace(seam_level, positions_at_level(d, seam_level)).first;
        m.positions[v] = Vec3f(it->second[v]);
      } else {
        const auto& p = m.parents[v];
        m.positions[v] = Vec3f((Vec3d(m.positions[p[0]]) + Vec3d(m.positions[p[1]])) * 0.5);
      }
    }
  });
  DecodedModel out;
  std::vector<const SemiRegularMesh*> meshes;
  for (uint32_t t = 0; t < n; ++t) {
    meshes.push_back(&decoded[t].mesh);
    out.tile_levels.push_back(decoded[t].shown_level);
  }
  out.mesh = weld_meshes(meshes, out.tile_levels);
  out.bytes_read = bytes_read;
  return out;
}

}  // namespace ooc::codec
