// Batch decoding of tiles: many tiles, each at its own level, laid out flat (BatchPlan) and decoded
// level by level over the whole batch, by OpenCL kernels (kernels/decode.cl) or by the same steps in
// C++ with oneTBB (the reference).
//
// Per level k = 1..L, over every tile of the batch that shows level k:
//   1. entropy decoding: one work-item per independent chunk (range decoder, adaptive contexts from
//      the parents' coefficients of level k - 1) gives the quantized details;
//   2. dequantization and frames: one work-item per new vertex turns its details into a world vector
//      in the local frame of the coarser level;
//   3. the inverse update on the coarser vertices, one work-item per updated vertex;
//   4. the inverse predict (butterfly stencils), one work-item per new vertex;
//   5. snapshots of the seam vertices whose neighbour shows level k (the seam rule of decode_model).
// Then positions become float, seams take the positions both sides agree on, and normals are summed
// from the finest triangles. Only the tiles' compressed bytes and the topology tables derived from
// their base meshes go to the device; positions and normals come back.
//
// Where the work is: building the plan (parsing, base decoding, subdivision, stencils) runs on the
// host, in the pool; the coefficient decoding and the arithmetic run on the device.
//
// Contracts: BatchPlan::build() validates every tile and throws ooc::Error (corrupt) naming the tile;
// decode_batch_cpu() and OpenClBatchDecoder::decode() are deterministic; both give the positions of
// codec::decode_tile() with decode_model()'s seam rule, the C++ path bit for bit, the OpenCL path
// within floating-point rounding; tiles shown at different levels meet without cracks on both paths.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "codec/tile_codec.h"
#include "kernels/opencl.h"
#include "ooc/container.h"
#include "ooc/mesh_io.h"

namespace ooc::kernels {

struct TileRequest {
  uint32_t tile = 0;                 // the tile's id in its container (neighbours name these)
  std::vector<uint8_t> bytes;        // a prefix of the tile's stream that holds at least its base
  int max_level = codec::kMaxLevels; // show at most this level
  std::vector<uint32_t> neighbours;  // per curve slot: the tile across it (kNoTile: none)
  // Per curve slot: the complete levels the tile across shows when it is decoded in another batch
  // (-1: not shown). A neighbour in the same batch is taken from the batch instead.
  std::vector<int> neighbour_levels;
};

// A vector whose resize() leaves trivial elements uninitialised: the plan's large tables are each
// written exactly once, in parallel, and zero-filling them first would be a serial pass over fresh
// memory (page faults), most of the plan's time outside the parsing.
template <class T>
struct UninitializedAllocator : std::allocator<T> {
  using std::allocator<T>::allocator;
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    if constexpr (sizeof...(Args) == 0) ::new (static_cast<void*>(p)) U;
    else ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};
template <class T>
using Table = std::vector<T, UninitializedAllocator<T>>;

// A decoded tile. Its arrays are Tables: the decoders write every entry, so that sizing them costs no
// zero-filling pass over fresh memory (at 20M faces, 600 MB of positions and normals a model).
struct TileGeometry {
  uint32_t tile = 0;
  int shown_level = 0, complete_levels = 0;
  Table<float> positions;      // xyz per vertex (the subdivision's numbering)
  Table<float> normals;        // xyz per vertex, unit length (zero for an isolated vertex)
  Table<uint32_t> triangles;   // 3 per triangle of the shown level, indices into positions
};

// The flat tables of a batch (global vertex ids: a tile's vertices are contiguous, in its numbering).
struct BatchPlan {
  std::vector<uint8_t> bytes;             // the tiles' bytes, concatenated
  std::vector<uint32_t> tile_ids;         // per batch tile: its container id
  std::vector<uint32_t> vertex_begin;     // per batch tile + 1: its first global vertex
  std::vector<uint32_t> triangle_begin;   // per batch tile + 1: its first triangle
  std::vector<int> shown_level, complete_levels;
  std::vector<codec::SemiRegularMesh> meshes;  // per batch tile: the topology (no positions: with_positions())
  int levels = 0;                         // the finest level shown by any tile
  codec::Quantizer quantizer = codec::Quantizer::scalar;  // the container's (lattice: see world details)

  std::vector<uint32_t> base_vertex;     // the base vertices (global ids)
  std::vector<double> base_xyz;         // 3 per base vertex: its position
  Table<int32_t> context_parents;   // 2 per vertex: the parents whose coefficients are contexts (-1: a base vertex)
  // Per vertex: its earlier neighbours on its level, as indices into its chunk (codec::earlier_neighbours;
  // none for base vertices).
  Table<codec::EarlierNeighbours> context_earlier;
  Table<uint8_t> curve;             // per vertex: on a boundary curve
  // Per chunk: byte begin, byte count, first vertex, vertices | mask << 16 | complete << 24 (mask:
  // interior components in bits 0-2, curve components in bits 3-5, the lattice quantizer in bit 6).
  Table<uint32_t> chunks;
  std::vector<uint32_t> chunk_begin;      // per level 1..L + 1: its first chunk (index k - 1)
  // Per new vertex, levels in order: vertex, a, b, c, d (-1: none), curve, first term, term count,
  // first weight, step set.
  static constexpr int kOddFields = 10;
  Table<int32_t> odd;
  std::vector<uint32_t> odd_begin;        // per level + 1
  Table<uint32_t> term_vertex;
  std::vector<double> weights;            // the stencils' weight lists (a few per tile and level)
  std::vector<double> step_sets;          // 3 per step set (tile, level, curve): dequantization steps (0: dropped)
  // Per updated coarse vertex: vertex, first update term, count; terms name new vertices (batch-wide);
  // every term of a vertex has its weight.
  Table<uint32_t> update_groups;
  Table<double> update_weight;            // per group
  std::vector<uint32_t> update_begin;     // per level + 1 (groups)
  Table<uint32_t> update_odd;
  // Snapshots taken after level m (m = 0: before level 1): (vertex, slot) pairs.
  std::vector<uint32_t> snapshots;
  std::vector<uint32_t> snapshot_begin;   // per level 0..L + 1
  // Seam fixes in vertex order per tile: (vertex, kind, a, b): kind 0 takes snapshot slot a, kind 1
  // the midpoint of vertices a and b (already fixed).
  std::vector<uint32_t> seams;
  std::vector<uint32_t> seam_begin;       // per batch tile + 1

  uint32_t vertex_count() const { return vertex_begin.empty() ? 0 : vertex_begin.back(); }
  uint32_t odd_count() const { return odd_begin.empty() ? 0 : odd_begin.back(); }
  uint32_t snapshot_count() const { return static_cast<uint32_t>(snapshots.size() / 2); }

  // Parses every tile (in the pool) and builds the tables. `where` names the container in errors.
  static BatchPlan build(const std::vector<TileRequest>& tiles, const codec::CodingParams& params, const std::string& where);
};

// The levels tiles are shown at, as the seam rule reads them: tile -> level clamped to the tile's
// levels (ids outside the index are left out).
using ShownLevels = std::unordered_map<uint32_t, int>;
ShownLevels shown_levels(const ContainerIndex& index, const std::vector<std::pair<uint32_t, int>>& shown);
// Per curve slot of `tile` (a valid id): the level the tile across is shown at, -1 when it is not.
std::vector<int> neighbour_levels(const ContainerIndex& index, uint32_t tile, const ShownLevels& shown);

// The requests for (tile, level) pairs of a container: levels 0..level of each tile (pages verified),
// read in the pool, and the tile's neighbours with the levels `shown` gives them (all of `tiles` when
// empty; a batch of a larger selection passes the whole selection).
std::vector<TileRequest> read_requests(const Container& container, const std::vector<std::pair<uint32_t, int>>& tiles,
                                       const std::vector<std::pair<uint32_t, int>>& shown = {});

// A tile's mesh (topology from the plan, moved or copied in) carrying its decoded positions, as
// codec::weld_meshes takes it.
codec::SemiRegularMesh with_positions(codec::SemiRegularMesh topology, const TileGeometry& geometry);

// The decoded tiles welded into one mesh at their seams (as codec::decode_model does).
TriangleMesh weld_geometry(const BatchPlan& plan, const std::vector<TileGeometry>& geometry);

// The reference: the plan's steps in C++, each step parallel over its items.
std::vector<TileGeometry> decode_batch_cpu(const BatchPlan& plan);

class OpenClBatchDecoder {
 public:
  // How the vertex normals are summed: per vertex over a vertex-to-triangle table built on the host
  // (many work-items: GPUs), or per tile over its triangles (a few long work-items: CPU devices, which
  // then need no table, and convert and seam-fix each tile's positions in the same pass, while they
  // are in the cache). The same sums in the same order either way.
  enum class Normals { for_device, per_vertex, per_tile };
  // Builds kernels/decode.cl for the context's device; throws Error(unsupported) when the device
  // lacks double precision or the build fails.
  explicit OpenClBatchDecoder(const Context& context, Normals normals = Normals::for_device);
  ~OpenClBatchDecoder();
  OpenClBatchDecoder(const OpenClBatchDecoder&) = delete;
  OpenClBatchDecoder& operator=(const OpenClBatchDecoder&) = delete;
  // With OOC_KERNEL_PROFILE set in the environment, each kernel launch waits for the device and prints
  // its time to stderr (for profiling; off otherwise). One call at a time per decoder: its kernels'
  // arguments and its device scratch buffers are its own. The scratch buffers (the working positions,
  // details, normals) are kept between calls and grown when a batch needs more, because a fresh
  // buffer's first touches cost page faults on a CPU device (a 20M batch of 2M vertices: ~200 MB).
  std::vector<TileGeometry> decode(const BatchPlan& plan) const;

 private:
  struct Kernels;
  struct Scratch;
  const Context& context_;
  bool per_tile_normals_ = false;
  std::unique_ptr<Kernels> kernels_;
  std::unique_ptr<Scratch> scratch_;
};

}  // namespace ooc::kernels
