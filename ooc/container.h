// The container: one file holding every tile's progressive stream, an index for random access, and
// checksums (docs/FORMAT.md gives it byte by byte).
//
//   header  168 bytes at offset 0: magic, major/minor version, flags, byte-order mark, page size, the
//           model's bounding box and global quantization lattice, where the tile data and the index
//           are, the index checksum, and the header's own checksum
//   tiles   the tile streams, level-major: every tile's level 0 (in tile id order), then every tile's
//           level 1, and so on, so that a coarse view reads one dense region and a close-up reads the
//           fine levels of its tiles only. A tile's stream is the concatenation of its level segments;
//           any prefix of it that ends at a level boundary decodes. The tile data is cut into fixed
//           pages of kPageBytes, each with a checksum in the index.
//   index   after the tiles: the model (input counts, the codec's parameters as an opaque blob), the
//           tile tree (boxes, children, tiles), the directory of the tile blocks and the page checksums
//   blocks  at the end: the tile entries in blocks of kBlockTiles consecutive tiles, each with its own
//           checksum, read when a tile of the block is first needed (container 5.0): per tile the byte
//           end, remaining geometric error and triangle count of every level, its box and the tile across
//           each of its curve slots. Compact (container 4.0): boxes relative to their node's, rounded
//           outwards; level errors as 16-bit codes rounded upwards (at most 0.1% above); the rest exact
//
// Pages are the unit of reading, caching and verification: reading level k of a tile reads the pages
// that hold bytes [0, level_end[k]) of it, verifies each and caches it (page_cache.h).
//
// Contracts: the writer writes to a temporary name and renames when finish() succeeds, so a container
// is complete or absent; add_tile() is thread-safe. open() reads the header and the index (and, unless
// asked for TileEntries::on_demand, every tile block), and validates the header, the index checksum and
// every offset and size against the file before returning; a tile block is verified before any of its
// entries is used, every page before any of its bytes is returned. Every problem throws ooc::Error
// naming the file and the place (page, tile, block, byte offset). Container's reads are thread-safe.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "ooc/geometry.h"
#include "ooc/io.h"

namespace ooc {

class PageCache;

inline constexpr uint32_t kNoTile = UINT32_MAX;
// 512 bytes: ooc codes whole models at about 1 bit per vertex, so a tile's level segment is typically
// tens of bytes to a few KiB, and what a view reads beyond the segments it needs is the rest of the
// pages they touch. 512 against 1024: 4-10% fewer bytes per close-up of the 20M sphere for 0.4% more
// file (the page checksums cost 4 bytes per page, 0.8% of the data); 256 saved 6% more for three times
// the checksums (BENCHMARKS.md).
inline constexpr uint32_t kPageBytes = 512;
// The header's bytes in this version (FORMAT.md): where the tile data starts.
inline constexpr uint32_t kHeaderBytes = 168;

struct TileEntry {
  std::vector<uint32_t> level_end;       // [k]: bytes of the tile's stream that decode levels 0..k
  std::vector<uint64_t> level_offset;    // [k]: where level k's segment lies in the file (from the sizes; not stored)
  std::vector<float> level_error;        // [k]: largest vertex displacement between level k and the finest (a bound for LOD)
  std::vector<uint64_t> level_triangles; // [k]: triangles of the tile shown at level k
  Box3 box;                              // holds the surface at every level
  std::vector<uint32_t> neighbours;      // per curve slot: the tile across it, or kNoTile
  int levels() const { return static_cast<int>(level_end.size()) - 1; }
  uint64_t bytes() const { return level_end.empty() ? 0 : level_end.back(); }
};

// Where a block of tile entries lies and what it covers (parse_index fills it; the writer ignores it).
struct TileBlock {
  uint64_t offset = 0, bytes = 0;      // in the file
  uint32_t checksum = 0;               // the low 32 bits of the XXH3-64 of its bytes
  std::vector<uint64_t> level_bytes;   // [k]: the bytes of its tiles' level-k segments
  std::vector<uint64_t> level_offset;  // [k]: where the first of them lies in the file
};
// Tiles per block: a close-up needs the entries of the tiles its frustum reaches, a few hundred bytes
// of 16 neighbouring tiles (ids follow the tree) are about one read, and the directory costs about
// 1.3 bytes per tile.
inline constexpr uint32_t kBlockTiles = 16;

struct TreeEntry {
  Box3 box;
  std::vector<uint32_t> children;
  std::vector<uint32_t> tiles;
};

// Header flags. A reader refuses a file with a flag it does not know, so a feature that older readers
// would misread sets one. kFlagCodecExtension: the codec parameters carry the quantizer's byte (the
// lattice quantizer, added in container 2.1), which a reader without it must not take for corruption.
constexpr uint32_t kFlagCodecExtension = 1u;

struct ContainerIndex {
  uint32_t flags = 0;                  // header flags (kFlag...), written by finish() and read back by open()
  uint64_t input_vertices = 0, input_triangles = 0;
  Box3 box;
  Vec3d lattice_origin{};              // the global quantization lattice of the base positions
  double lattice_step = 0;             //   (also in codec_params; here for readers without the codec)
  std::vector<uint8_t> codec_params;   // the codec's model-wide parameters (opaque here)
  std::vector<TreeEntry> tree;         // node 0 is the root
  // Every tile's entry; with TileEntries::on_demand an entry is empty (no levels) until its block is
  // loaded (Container::tile, load_tiles).
  std::vector<TileEntry> tiles;
  uint32_t block_tiles = kBlockTiles;  // as read (the writer always writes kBlockTiles)
  std::vector<TileBlock> blocks;       // as read
  std::vector<uint32_t> page_checksum; // per page of the tile data: the low 32 bits of its XXH3-64
};

// The same tree with fewer nodes, for a smaller index and a shorter culling walk: a node without tiles
// and with one child is replaced by that child, and a leaf that holds one tile is folded into its
// parent (the tile is listed there). Every tile stays under the same boxes (node boxes are unions of
// what they hold), so the tiles a camera sees are the same. Nodes unreachable from the root are
// dropped; node 0 stays the root; parents come before their children.
std::vector<TreeEntry> simplified_tree(const std::vector<TreeEntry>& tree);

// The checksum of a byte range (XXH3, 64 bits).
uint64_t checksum64(std::span<const uint8_t> bytes);

class ContainerWriter {
 public:
  explicit ContainerWriter(const std::string& path);
  ~ContainerWriter();
  // Takes a tile's stream (any order; ids are indices into the final index). The level segments wait
  // in temporary files next to the output (one per level) until finish() lays them out.
  void add_tile(uint32_t id, std::span<const uint8_t> bytes, TileEntry entry);
  // Writes the tile data level by level, the index and the header, fsyncs, then renames the file into
  // place. `index.tiles` and `index.page_checksum` are replaced by the added tiles (exactly ids
  // 0..n-1) and their pages.
  void finish(ContainerIndex index);

 private:
  struct Segments;
  void write_data(const uint8_t* data, size_t n);
  AtomicOutputFile file_;
  std::unique_ptr<Segments> segments_;
  std::vector<TileEntry> tiles_;
  std::vector<std::vector<uint64_t>> spilled_at_;  // [id][k]: offset in level k's temporary file
  std::vector<uint8_t> added_;
  std::vector<uint32_t> page_checksum_;
  std::vector<uint8_t> page_;  // the tile data of the page being filled
  mutable std::mutex mutex_;
};

// Whether open() reads every tile block (all: index().tiles is complete) or none (on_demand: a block
// is read, verified and parsed when one of its tiles is first asked for, which a close-up of a large
// model needs for a fraction of them).
enum class TileEntries { all, on_demand };

class Container {
 public:
  // Opens a container; with a cache, pages are read through it (a cache may serve several containers).
  static std::unique_ptr<Container> open(const std::string& path, std::shared_ptr<PageCache> cache = nullptr,
                                         TileEntries entries = TileEntries::all);
  ~Container();
  Container(const Container&) = delete;
  Container& operator=(const Container&) = delete;

  // With TileEntries::on_demand, read a tile's entry here only after tile() or load_tiles() covered it.
  const ContainerIndex& index() const { return index_; }
  // A tile's entry, its block loaded first when needed (throws ooc::Error naming the block when it is
  // corrupt; a later call tries again). Thread-safe, like load_tiles().
  const TileEntry& tile(uint32_t tile) const;
  // Loads the blocks that hold these tiles (ids out of range are ignored).
  void load_tiles(std::span<const uint32_t> tiles) const;
  void load_all_tiles() const;
  bool tile_loaded(uint32_t tile) const;
  const std::string& path() const { return path_; }
  uint64_t file_bytes() const { return file_bytes_; }
  uint64_t data_bytes() const { return data_bytes_; }  // the tile data (the pages)
  int major_version() const { return major_; }
  int minor_version() const { return minor_; }
  uint64_t page_count() const { return index_.page_checksum.size(); }
  // The first bytes of a tile: levels 0..level (clamped).
  std::vector<uint8_t> read_levels(uint32_t tile, int level) const;
  // The first `bytes` bytes of a tile (clamped).
  std::vector<uint8_t> read_prefix(uint32_t tile, uint64_t bytes) const;
  // Asks the operating system to start reading the pages of levels 0..level of a tile (returns at
  // once; a later read finds them in memory).
  void prefetch(uint32_t tile, int level) const;
  // Bytes read from the file since open() (header and index included), for the loader's statistics.
  uint64_t bytes_read() const;

 private:
  Container() = default;
  void read_at(uint64_t offset, void* data, size_t n) const;
  void load_block(size_t block) const;
  // Parses a block's bytes into its tiles' entries and marks it loaded (under its once flag).
  void install_block(size_t block, std::span<const uint8_t> bytes) const;
  // Page `page` of the tile data, verified (through the cache when there is one).
  std::shared_ptr<const std::vector<uint8_t>> page(uint64_t page, uint32_t tile) const;
  std::vector<uint8_t> load_page(uint64_t page, uint32_t tile) const;
  std::string path_;
  int fd_ = -1;
  uint64_t file_bytes_ = 0, data_offset_ = 0, data_bytes_ = 0;
  int major_ = 0, minor_ = 0;
  uint64_t cache_id_ = 0;
  std::shared_ptr<PageCache> cache_;
  // Tile entries are filled in place by load_block(), once per block under its flag; nothing else in
  // the index changes after open().
  mutable ContainerIndex index_;
  float error_scale_ = 0;            // the index's, for the level error codes in the blocks
  std::vector<uint32_t> tile_node_;  // per tile: the node its box is relative to
  mutable std::unique_ptr<std::once_flag[]> block_once_;
  mutable std::unique_ptr<std::atomic<bool>[]> block_loaded_;
  mutable std::atomic<uint64_t> bytes_read_{0};
};

// Whether a file begins with the container's magic (false when it cannot be read): what tools that take
// meshes or containers look at before choosing a reader.
bool is_container_file(const std::string& path);

// Index (de)serialization, exposed for tests and fuzzing. serialize_index() gives the index followed by
// the tile blocks, as they follow the tile data in a file; parse_index() reads the same (every block)
// and validates everything against the tile data [data_offset, data_offset + data_bytes), throwing
// ooc::Error (corrupt) naming the place.
std::vector<uint8_t> serialize_index(const ContainerIndex& index);
ContainerIndex parse_index(std::span<const uint8_t> bytes, uint64_t data_offset, uint64_t data_bytes, const std::string& where);
// The index without the tile blocks (entries empty; block offsets as if the blocks began at
// `blocks_offset`): what open() reads first. The index ends with the page checksums, then the block
// checksums (4 bytes each), which the fuzzer's fix-up rewrites.
ContainerIndex parse_index_directory(std::span<const uint8_t> bytes, uint64_t data_offset, uint64_t data_bytes, uint64_t blocks_offset,
                                     const std::string& where);

}  // namespace ooc
