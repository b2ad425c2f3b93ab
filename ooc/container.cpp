#include "ooc/container.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include "ooc/bytes.h"
#include "ooc/error.h"
#include "ooc/page_cache.h"

namespace ooc {

namespace {

constexpr char kMagic[8] = {'O', 'O', 'C', 'T', 'I', 'L', 'E', 'S'};
// 11.0: the base chunk's candidates ranked with a unary index, `more` contexts from the boundary found
// so far, escapes by recency, positions in the order of most parallelograms; 10.0: the details' contexts take the same level's earlier neighbours in the chunk (zero flags,
// magnitudes, signs); 9.0: every context's probability the mean of a slow and a fast estimate, magnitudes with 4 unary
// bins and a context-coded Exp-Golomb exponent; 8.0: the update step's weight 0.375;
// 7.0: the details' signs coded with contexts (the parents' and the previous detail's signs);
// 6.0: the base mesh's positions after its connectivity, interior ones in a local frame, and the
// codec parameters' steps as eighth-octave exponents of the header's lattice step;
// 5.0: the tile entries in checksummed blocks after the index, read on demand, and 512-byte pages;
// 4.0: the compact index (boxes relative to their node, 16-bit level errors, triangle counts and ids
// as differences); 3.0: the butterfly's wing vertices (2.x tiles were coded with a predictor that took
// the edge's own triangles for its wings); 2.1 had defined kFlagCodecExtension, which 3.0 keeps.
constexpr uint16_t kMajor = 11;
constexpr uint16_t kMinor = 0;
constexpr uint32_t kByteOrderMark = 0x01020304;  // 04 03 02 01 in a little-endian file
constexpr uint32_t kKnownFlags = kFlagCodecExtension;
constexpr uint32_t kMaxHeaderBytes = 4096;
constexpr uint32_t kMaxLevels = 16;
constexpr uint64_t kMaxTileTriangles = uint64_t{1} << 60;  // per tile and level (the index codes 4x differences)

// The 2.0 header. A later minor version may append fields (header_bytes grows); the checksum is
// always the header's last 8 bytes.
struct Header {
  char magic[8];
  uint16_t major;
  uint16_t minor;
  uint32_t flags;
  uint32_t byte_order;
  uint32_t header_bytes;
  uint32_t page_bytes;
  uint32_t reserved;
  uint64_t file_bytes;
  uint64_t data_offset;
  uint64_t data_bytes;
  uint64_t index_offset;
  uint64_t index_bytes;
  uint64_t index_checksum;
  double lattice_origin[3];
  double lattice_step;
  double box_lo[3];
  double box_hi[3];
  uint64_t header_checksum;  // of the header bytes before it
};
static_assert(sizeof(Header) == kHeaderBytes);
static_assert(offsetof(Header, header_checksum) == kHeaderBytes - 8);

uint64_t checksum_of_header(const uint8_t* bytes, uint32_t header_bytes) { return XXH3_64bits(bytes, header_bytes - 8); }

uint32_t page_checksum(std::span<const uint8_t> bytes) { return static_cast<uint32_t>(XXH3_64bits(bytes.data(), bytes.size())); }

uint64_t pages_for(uint64_t data_bytes) { return (data_bytes + kPageBytes - 1) / kPageBytes; }

}  // namespace

uint64_t checksum64(std::span<const uint8_t> bytes) { return XXH3_64bits(bytes.data(), bytes.size()); }

// --- index

namespace {

// Boxes in the index are stored relative to a reference box (a node's parent, a tile's node): each
// coordinate as a step of 1/255 of the reference's extent, lo rounded down and hi up, so that the
// stored box still holds what it bounds. A box that its reference cannot express this way (no
// reference, an empty or infinite one, or a box reaching outside it) is stored as f32.
enum BoxKind : uint8_t { kBoxEmpty = 0, kBoxRelative = 1, kBoxExplicit = 2 };
constexpr int kBoxSteps = 255;

double box_step(const Box3& reference, int c, int q) {
  return reference.lo[c] + (reference.hi[c] - reference.lo[c]) * (double(q) / kBoxSteps);
}

bool usable_reference(const Box3* reference) {
  if (!reference || reference->empty()) return false;
  for (int c = 0; c < 3; ++c)
    if (!std::isfinite(reference->lo[c]) || !std::isfinite(reference->hi[c]) || !(reference->lo[c] <= reference->hi[c])) return false;
  return true;
}

Box3 explicit_box(const Box3& b) {
  Box3 out;
  for (int c = 0; c < 3; ++c) {
    auto lo = static_cast<float>(b.lo[c]);
    if (double(lo) > b.lo[c]) lo = std::nextafter(lo, -std::numeric_limits<float>::infinity());
    auto hi = static_cast<float>(b.hi[c]);
    if (double(hi) < b.hi[c]) hi = std::nextafter(hi, std::numeric_limits<float>::infinity());
    out.lo[c] = lo;
    out.hi[c] = hi;
  }
  return out;
}

// Writes `b` and returns the box a reader will decode (which holds `b`).
Box3 put_box(ByteWriter& w, const Box3& b, const Box3* reference) {
  if (b.empty()) {
    w.put(uint8_t{kBoxEmpty});
    return Box3{};
  }
  if (usable_reference(reference)) {
    uint8_t q[6];
    bool fits = true;
    for (int c = 0; c < 3 && fits; ++c) {
      if (!(b.lo[c] <= b.hi[c])) fits = false;
      // lo: the largest step at or below it; hi: the smallest step at or above it.
      int lo = -1, hi = -1;
      for (int k = kBoxSteps; k >= 0 && lo < 0; --k)
        if (box_step(*reference, c, k) <= b.lo[c]) lo = k;
      for (int k = 0; k <= kBoxSteps && hi < 0; ++k)
        if (box_step(*reference, c, k) >= b.hi[c]) hi = k;
      if (lo < 0 || hi < 0 || lo > hi) fits = false;
      q[c] = static_cast<uint8_t>(std::max(lo, 0));
      q[3 + c] = static_cast<uint8_t>(std::max(hi, 0));
    }
    if (fits) {
      w.put(uint8_t{kBoxRelative});
      Box3 out;
      for (int c = 0; c < 3; ++c) {
        w.put(q[c]);
        out.lo[c] = box_step(*reference, c, q[c]);
      }
      for (int c = 0; c < 3; ++c) {
        w.put(q[3 + c]);
        out.hi[c] = box_step(*reference, c, q[3 + c]);
      }
      return out;
    }
  }
  w.put(uint8_t{kBoxExplicit});
  const Box3 out = explicit_box(b);
  for (int c = 0; c < 3; ++c) w.put(static_cast<float>(out.lo[c]));
  for (int c = 0; c < 3; ++c) w.put(static_cast<float>(out.hi[c]));
  return out;
}

// A box as read, before its reference is known.
struct StoredBox {
  uint8_t kind = kBoxEmpty;
  uint8_t q[6] = {};
  float f[6] = {};
};

// False when the box is truncated, of an unknown kind, or relative with a lo step above its hi step.
bool read_stored_box(ByteReader& r, StoredBox& b) {
  if (!r.get(b.kind)) return false;
  if (b.kind == kBoxRelative) {
    for (uint8_t& q : b.q)
      if (!r.get(q)) return false;
    for (int c = 0; c < 3; ++c)
      if (b.q[c] > b.q[3 + c]) return false;
  } else if (b.kind == kBoxExplicit) {
    for (float& f : b.f)
      if (!r.get(f)) return false;
  } else if (b.kind != kBoxEmpty) {
    return false;
  }
  return true;
}

// False for a relative box without a usable reference.
bool resolve_box(const StoredBox& b, const Box3* reference, Box3& out) {
  out = Box3{};
  if (b.kind == kBoxExplicit) {
    for (int c = 0; c < 3; ++c) {
      out.lo[c] = b.f[c];
      out.hi[c] = b.f[3 + c];
    }
  } else if (b.kind == kBoxRelative) {
    if (!usable_reference(reference)) return false;
    for (int c = 0; c < 3; ++c) {
      out.lo[c] = box_step(*reference, c, b.q[c]);
      out.hi[c] = box_step(*reference, c, b.q[3 + c]);
    }
  }
  return true;
}

// Level errors as 16-bit codes of a float relative to the index's error scale s: 0 is 0, and code
// c = (e << 10) | m stands for s * (1024 + m) * 2^(e - 73), 62 octaves below 2s in steps of 1/1024;
// the writer takes the smallest code at or above the error, so LOD stays conservative.
float error_of_code(float scale, uint16_t code) {
  if (code == 0) return 0;
  const double d = std::ldexp(double(scale) * double(1024 + (code & 1023)), int(code >> 10) - 73);
  auto f = static_cast<float>(d);
  if (double(f) < d) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}

uint16_t code_of_error(float scale, float error) {
  if (!(error > 0)) return 0;
  uint32_t lo = 1, hi = 65535;  // error_of_code increases with the code; error <= scale < error_of_code(65535)
  while (lo < hi) {
    const uint32_t mid = (lo + hi) / 2;
    if (error_of_code(scale, static_cast<uint16_t>(mid)) >= error) hi = mid;
    else lo = mid + 1;
  }
  return static_cast<uint16_t>(lo);
}

// The node each tile's box is relative to: the lowest-id node that lists it (none: the root).
std::vector<uint32_t> tile_reference_nodes(const std::vector<TreeEntry>& tree, size_t tiles) {
  std::vector<uint32_t> node(tiles, kNoTile);
  for (uint32_t n = 0; n < tree.size(); ++n)
    for (uint32_t t : tree[n].tiles)
      if (t < tiles && node[t] == kNoTile) node[t] = n;
  if (!tree.empty())
    for (uint32_t& n : node)
      if (n == kNoTile) n = 0;
  return node;
}

// Nodes parents first: from the root, then from every other node without a parent (ids ascending).
// `parent[n]` is the node's parent or kNoTile. Nodes on a cycle are left out.
std::vector<uint32_t> parents_first(const std::vector<TreeEntry>& tree, const std::vector<uint32_t>& parent) {
  std::vector<uint32_t> order, stack;
  order.reserve(tree.size());
  std::vector<uint8_t> done(tree.size(), 0);
  for (uint32_t root = 0; root < tree.size(); ++root) {
    if (parent[root] != kNoTile || done[root]) continue;
    stack.push_back(root);
    while (!stack.empty()) {
      const uint32_t n = stack.back();
      stack.pop_back();
      if (done[n]) continue;
      done[n] = 1;
      order.push_back(n);
      for (uint32_t c : tree[n].children)
        if (c < tree.size() && !done[c]) stack.push_back(c);
    }
  }
  return order;
}

std::vector<uint32_t> parents_of(const std::vector<TreeEntry>& tree) {
  std::vector<uint32_t> parent(tree.size(), kNoTile);
  for (uint32_t n = 0; n < tree.size(); ++n)
    for (uint32_t c : tree[n].children)
      if (c < tree.size() && c != 0 && parent[c] == kNoTile) parent[c] = n;
  return parent;
}

// The node whose box a node's box is relative to: its parent; node 0's box for a node without one;
// none (kNoTile) for node 0.
uint32_t reference_node(uint32_t n, const std::vector<uint32_t>& parent) { return n == 0 ? kNoTile : parent[n] != kNoTile ? parent[n] : 0; }

}  // namespace

std::vector<TreeEntry> simplified_tree(const std::vector<TreeEntry>& tree) {
  std::vector<TreeEntry> out;
  if (tree.empty()) return out;
  std::vector<uint8_t> seen(tree.size(), 0);
  // Follows chains of tile-less single-child nodes (each node once, so a malformed tree cannot loop).
  auto resolve = [&](uint32_t n) {
    while (tree[n].tiles.empty() && tree[n].children.size() == 1 && tree[n].children[0] < tree.size() && !seen[tree[n].children[0]]) {
      seen[n] = 1;
      n = tree[n].children[0];
    }
    seen[n] = 1;
    return n;
  };
  std::vector<std::pair<uint32_t, uint32_t>> pending;  // (node of `tree`, its id in `out`)
  out.push_back({});
  pending.push_back({resolve(0), 0});
  while (!pending.empty()) {
    const auto [from, to] = pending.back();
    pending.pop_back();
    out[to].box = tree[from].box;
    out[to].tiles = tree[from].tiles;
    for (uint32_t c : tree[from].children) {
      if (c >= tree.size() || seen[c]) continue;
      const uint32_t child = resolve(c);
      if (tree[child].children.empty() && tree[child].tiles.size() == 1) {
        out[to].tiles.push_back(tree[child].tiles[0]);
        continue;
      }
      const auto id = static_cast<uint32_t>(out.size());
      out[to].children.push_back(id);
      out.push_back({});
      pending.push_back({child, id});
    }
  }
  return out;
}

namespace {

struct IndexParts {
  std::vector<uint8_t> index;   // what the header's index_offset / index_bytes / index_checksum describe
  std::vector<uint8_t> blocks;  // the tile blocks, after it
};

uint32_t block_count(uint64_t tiles, uint32_t block_tiles) { return static_cast<uint32_t>((tiles + block_tiles - 1) / block_tiles); }

IndexParts serialize_parts(const ContainerIndex& index) {
  // The boxes as decoded, parents first, so that each is written relative to what a reader will have.
  const std::vector<uint32_t> parent = parents_of(index.tree);
  std::vector<Box3> node_box(index.tree.size());
  std::vector<std::vector<uint8_t>> node_box_bytes(index.tree.size());
  for (uint32_t n : parents_first(index.tree, parent)) {
    const uint32_t ref = reference_node(n, parent);
    ByteWriter bw(node_box_bytes[n]);
    const Box3* reference = ref == kNoTile ? nullptr : &node_box[ref];
    node_box[n] = put_box(bw, index.tree[n].box, reference);
  }
  const std::vector<uint32_t> tile_node = tile_reference_nodes(index.tree, index.tiles.size());
  float error_scale = 0;
  size_t level_slots = 0;
  for (const TileEntry& t : index.tiles) {
    for (float e : t.level_error) error_scale = std::max(error_scale, e);
    level_slots = std::max(level_slots, t.level_end.size());
  }

  IndexParts out;
  ByteWriter w(out.index);
  w.varint(index.input_vertices);
  w.varint(index.input_triangles);
  w.varint(index.codec_params.size());
  w.bytes(index.codec_params);
  w.put(error_scale);
  w.varint(index.tree.size());
  int64_t previous_tile = -1;
  for (uint32_t n = 0; n < index.tree.size(); ++n) {
    const TreeEntry& e = index.tree[n];
    if (node_box_bytes[n].empty()) {
      ByteWriter bw(node_box_bytes[n]);  // on a cycle (a reader refuses it): written without a reference
      put_box(bw, e.box, nullptr);
    }
    w.bytes(node_box_bytes[n]);
    w.varint(e.children.size());
    int64_t previous = n;
    for (uint32_t c : e.children) {
      w.svarint(int64_t{c} - previous - 1);
      previous = c;
    }
    w.varint(e.tiles.size());
    for (uint32_t t : e.tiles) {
      w.svarint(int64_t{t} - previous_tile - 1);
      previous_tile = t;
    }
  }
  w.varint(index.tiles.size());
  w.varint(kBlockTiles);
  w.varint(level_slots);
  const uint32_t blocks = block_count(index.tiles.size(), kBlockTiles);
  std::vector<uint32_t> block_checksums;
  for (uint32_t b = 0; b < blocks; ++b) {
    const size_t first = size_t{b} * kBlockTiles, last = std::min(index.tiles.size(), first + kBlockTiles);
    std::vector<uint8_t> block;
    ByteWriter bw(block);
    std::vector<uint64_t> level_bytes(level_slots, 0);
    for (size_t i = first; i < last; ++i) {
      const TileEntry& t = index.tiles[i];
      // The level count, and in its low bit whether the triangle counts quadruple (ooc-build's always
      // do): then only level 0's count follows.
      bool quadruple = true;
      for (size_t k = 1; k < t.level_triangles.size(); ++k) quadruple &= t.level_triangles[k] == 4 * t.level_triangles[k - 1];
      bw.varint(2 * uint64_t{t.level_end.size()} + (quadruple ? 1 : 0));
      uint32_t previous = 0;
      for (size_t k = 0; k < t.level_end.size(); ++k) {
        bw.varint(t.level_end[k] - previous);
        level_bytes[k] += t.level_end[k] - previous;
        previous = t.level_end[k];
      }
      for (float e : t.level_error) bw.put(code_of_error(error_scale, e));
      for (size_t k = 0; k < t.level_triangles.size(); ++k)
        if (k == 0) bw.varint(t.level_triangles[0]);
        else if (!quadruple) bw.svarint(static_cast<int64_t>(t.level_triangles[k] - 4 * t.level_triangles[k - 1]));
      put_box(bw, t.box, tile_node[i] == kNoTile ? nullptr : &node_box[tile_node[i]]);
      bw.varint(t.neighbours.size());
      for (uint32_t n : t.neighbours) {
        if (n == kNoTile) {
          bw.varint(0);
          continue;
        }
        bw.varint(zigzag(int64_t{n} - int64_t(i)) + 1);
      }
    }
    w.varint(block.size());
    for (uint64_t n : level_bytes) w.varint(n);
    block_checksums.push_back(page_checksum(block));
    out.blocks.insert(out.blocks.end(), block.begin(), block.end());
  }
  // Checksums last, fixed-size, where a fix-up after a mutation can find them.
  w.varint(index.page_checksum.size());
  for (uint32_t c : index.page_checksum) w.put(c);
  for (uint32_t c : block_checksums) w.put(c);
  return out;
}

// Reads counted and signed fields for the index and the tile blocks, failing (corrupt) with the place:
// `prefix` what `at` position.
class FieldReader {
 public:
  FieldReader(ByteReader& r, std::string prefix, std::string at) : r_(r), prefix_(std::move(prefix)), at_(std::move(at)) {}
  [[noreturn]] void bad(const std::string& what) const {
    fail(ErrorKind::corrupt, prefix_ + what + at_ + std::to_string(r_.position()) + ")");
  }
  // A count, refused above `limit` or above what the bytes left could hold.
  uint64_t count(uint64_t limit, const char* what) const {
    uint64_t n = 0;
    if (!r_.varint(n)) bad(std::string("truncated ") + what);
    if (n > limit || n > r_.remaining() + 1) bad(std::string(what) + " out of range");
    return n;
  }
  // A difference, refused beyond +-limit (so that sums of it cannot overflow).
  int64_t signed_value(int64_t limit, const char* what) const {
    int64_t v = 0;
    if (!r_.svarint(v)) bad(std::string("truncated ") + what);
    if (v < -limit || v > limit) bad(std::string(what) + " out of range");
    return v;
  }

 private:
  ByteReader& r_;
  std::string prefix_, at_;
};

// The index (without the blocks' contents): the tree, the block directory (offsets resolved: the blocks
// start at `blocks_offset`), the page checksums; tile entries empty. `consumed`: the index's length.
struct Directory {
  ContainerIndex index;
  float error_scale = 0;
  std::vector<uint32_t> tile_node;  // per tile: the node its box is relative to
  size_t consumed = 0;
};

Directory parse_directory(std::span<const uint8_t> bytes, uint64_t data_offset, uint64_t data_bytes, uint64_t blocks_offset,
                          const std::string& where) {
  ByteReader r(bytes);
  const FieldReader f(r, where + ": index: ", " (at index byte ");
  auto bad = [&](const std::string& what) { f.bad(what); };
  auto count = [&](uint64_t limit, const char* what) { return f.count(limit, what); };
  auto signed_value = [&](int64_t limit, const char* what) { return f.signed_value(limit, what); };
  Directory d;
  ContainerIndex& index = d.index;
  if (!r.varint(index.input_vertices) || !r.varint(index.input_triangles)) bad("truncated model block");
  const uint64_t params = count(1u << 24, "codec parameter size");
  index.codec_params.assign(r.rest().begin(), r.rest().begin() + static_cast<std::ptrdiff_t>(std::min<uint64_t>(params, r.remaining())));
  if (!r.skip(params)) bad("truncated codec parameters");
  if (!r.get(d.error_scale)) bad("truncated error scale");
  if (!(d.error_scale >= 0) || !std::isfinite(d.error_scale)) bad("bad error scale");
  const uint64_t nodes = count(1u << 26, "tree node count");
  index.tree.resize(nodes);
  std::vector<StoredBox> node_boxes(nodes);
  int64_t previous_tile = -1;
  for (uint32_t i = 0; i < nodes; ++i) {
    TreeEntry& n = index.tree[i];
    if (!read_stored_box(r, node_boxes[i])) bad("truncated or bad box");
    const uint64_t children = count(nodes, "child count");
    int64_t previous = i;
    for (uint64_t k = 0; k < children; ++k) {
      const int64_t c = previous + 1 + signed_value(int64_t{1} << 27, "child id");
      if (c < 0 || uint64_t(c) >= nodes) bad("child id out of range");
      n.children.push_back(static_cast<uint32_t>(c));
      previous = c;
    }
    const uint64_t tiles = count(1u << 30, "node tile count");
    for (uint64_t k = 0; k < tiles; ++k) {
      const int64_t t = previous_tile + 1 + signed_value(int64_t{1} << 33, "node tile id");
      if (t < 0 || t > int64_t{UINT32_MAX} - 1) bad("node tile id out of range");
      n.tiles.push_back(static_cast<uint32_t>(t));
      previous_tile = t;
    }
  }
  // A tree: node 0 is nobody's child, every other node the child of at most one, and no cycles.
  std::vector<uint32_t> parent(index.tree.size(), kNoTile);
  for (uint32_t i = 0; i < nodes; ++i)
    for (uint32_t c : index.tree[i].children) {
      if (c == 0 || parent[c] != kNoTile) bad("the tile tree is not a tree (node " + std::to_string(c) + ")");
      parent[c] = i;
    }
  const std::vector<uint32_t> order = parents_first(index.tree, parent);
  if (order.size() != index.tree.size()) bad("the tile tree has a cycle");
  for (uint32_t n : order) {
    const uint32_t ref = reference_node(n, parent);
    if (!resolve_box(node_boxes[n], ref == kNoTile ? nullptr : &index.tree[ref].box, index.tree[n].box))
      bad("node " + std::to_string(n) + ": a box relative to no usable box");
  }

  const uint64_t tiles = count(1u << 30, "tile count");
  index.tiles.resize(tiles);
  for (const TreeEntry& n : index.tree)
    for (uint32_t t : n.tiles)
      if (t >= tiles) bad("a tree node names tile " + std::to_string(t) + " of " + std::to_string(tiles));
  d.tile_node = tile_reference_nodes(index.tree, tiles);
  const uint64_t block_tiles = count(1u << 16, "tiles per block");
  if (block_tiles == 0) bad("tiles per block out of range");
  index.block_tiles = static_cast<uint32_t>(block_tiles);
  const uint64_t level_slots = count(kMaxLevels + 1, "level slot count");
  if (tiles > 0 && level_slots == 0) bad("level slot count out of range");
  const uint64_t blocks = block_count(tiles, index.block_tiles);
  if (blocks > r.remaining()) bad("block count out of range");
  index.blocks.resize(blocks);
  uint64_t blocks_end = blocks_offset;
  std::vector<uint64_t> level_total(level_slots, 0);
  for (uint64_t b = 0; b < blocks; ++b) {
    TileBlock& block = index.blocks[b];
    block.offset = blocks_end;
    if (!r.varint(block.bytes) || block.bytes > UINT32_MAX) bad("truncated or bad block size");
    blocks_end += block.bytes;
    block.level_bytes.resize(level_slots);
    for (uint64_t k = 0; k < level_slots; ++k) {
      if (!r.varint(block.level_bytes[k]) || block.level_bytes[k] > data_bytes) bad("truncated or bad block level size");
      level_total[k] += block.level_bytes[k];
      if (level_total[k] > data_bytes) bad("the blocks' levels hold more than the tile data");
    }
  }
  // Where each block's segments lie: level-major, tiles in id order within a level; they must fill the data.
  uint64_t at = data_offset;
  for (uint64_t k = 0; k < level_slots; ++k)
    for (TileBlock& block : index.blocks) {
      block.level_offset.push_back(at);
      at += block.level_bytes[k];
      if (at - data_offset > data_bytes) bad("the blocks' levels hold more than the tile data");
    }
  if (at - data_offset != data_bytes) bad("the tile data holds " + std::to_string(data_bytes) + " bytes, the levels " + std::to_string(at - data_offset));
  const uint64_t pages = count(uint64_t{1} << 40, "page count");
  if (pages != pages_for(data_bytes)) bad(std::to_string(pages) + " page checksums for " + std::to_string(pages_for(data_bytes)) + " pages");
  index.page_checksum.resize(pages);
  for (uint32_t& c : index.page_checksum)
    if (!r.get(c)) bad("truncated page checksums");
  for (TileBlock& block : index.blocks)
    if (!r.get(block.checksum)) bad("truncated block checksums");
  d.consumed = r.position();
  return d;
}

// The entries of block `b` from its bytes (verified against the directory's checksum first).
void parse_block(std::span<const uint8_t> bytes, ContainerIndex& index, size_t b, float error_scale, const std::vector<uint32_t>& tile_node,
                 const std::string& where) {
  const TileBlock& block = index.blocks[b];
  const size_t first = b * index.block_tiles, last = std::min(index.tiles.size(), first + index.block_tiles);
  const std::string name = where + ": tile block " + std::to_string(b) + " (tiles " + std::to_string(first) + ".." + std::to_string(last - 1) +
                           ", file bytes " + std::to_string(block.offset) + ".." + std::to_string(block.offset + block.bytes) + ")";
  if (bytes.size() != block.bytes || page_checksum(bytes) != block.checksum) fail(ErrorKind::corrupt, name + ": checksum mismatch");
  ByteReader r(bytes);
  const FieldReader f(r, name + ": ", " (at block byte ");
  auto bad = [&](const std::string& what) { f.bad(what); };
  auto count = [&](uint64_t limit, const char* what) { return f.count(limit, what); };
  auto signed_value = [&](int64_t limit, const char* what) { return f.signed_value(limit, what); };
  const size_t level_slots = block.level_bytes.size();
  std::vector<uint64_t> level_at(level_slots, 0);  // bytes of the block's level-k segments so far
  std::vector<TileEntry> entries(last - first);
  for (size_t i = first; i < last; ++i) {
    TileEntry& t = entries[i - first];
    const std::string tile = "tile " + std::to_string(i);
    const uint64_t levels_and_flag = count(2 * kMaxLevels + 3, "tile level count");
    const uint64_t levels = levels_and_flag >> 1;
    const bool quadruple = (levels_and_flag & 1) != 0;
    if (levels == 0) bad(tile + " has no levels");
    if (levels > level_slots) bad(tile + " has more levels than the index's level slots");
    uint64_t end = 0;
    for (uint64_t k = 0; k < levels; ++k) {
      uint64_t size = 0;
      if (!r.varint(size)) bad("truncated level sizes");
      end += size;
      if (end > UINT32_MAX || size > block.level_bytes[k] - level_at[k]) bad(tile + " level " + std::to_string(k) + " lies outside its block's segments");
      t.level_end.push_back(static_cast<uint32_t>(end));
      t.level_offset.push_back(block.level_offset[k] + level_at[k]);
      level_at[k] += size;
    }
    t.level_error.resize(levels);
    for (float& e : t.level_error) {
      uint16_t code = 0;
      if (!r.get(code)) bad("truncated level errors");
      e = error_of_code(error_scale, code);
      if (!std::isfinite(e)) bad(tile + ": bad level error");
    }
    t.level_triangles.resize(levels);
    for (size_t k = 0; k < levels; ++k) {
      if (k == 0) {
        if (!r.varint(t.level_triangles[0])) bad("truncated level triangle count");
      } else {
        const auto four = static_cast<int64_t>(4 * t.level_triangles[k - 1]);  // <= 2^62, checked below
        t.level_triangles[k] = static_cast<uint64_t>(four + (quadruple ? 0 : signed_value((int64_t{1} << 62) - 1, "level triangle count")));
      }
      if (t.level_triangles[k] > kMaxTileTriangles) bad(tile + ": level triangle count out of range");
    }
    StoredBox box;
    if (!read_stored_box(r, box)) bad("truncated or bad box");
    if (!resolve_box(box, tile_node[i] == kNoTile ? nullptr : &index.tree[tile_node[i]].box, t.box)) bad(tile + ": a box relative to no usable box");
    const uint64_t slots = count(1u << 20, "slot count");
    for (uint64_t s = 0; s < slots; ++s) {
      uint64_t v = 0;
      if (!r.varint(v)) bad("truncated neighbour");
      if (v == 0) {
        t.neighbours.push_back(kNoTile);
        continue;
      }
      const int64_t n = int64_t(i) + unzigzag(v - 1);
      if (n < 0 || uint64_t(n) >= index.tiles.size()) bad("neighbour out of range");
      t.neighbours.push_back(static_cast<uint32_t>(n));
    }
  }
  for (size_t k = 0; k < level_slots; ++k)
    if (level_at[k] != block.level_bytes[k])
      bad("its tiles' level " + std::to_string(k) + " holds " + std::to_string(level_at[k]) + " bytes, the directory says " + std::to_string(block.level_bytes[k]));
  if (r.remaining() != 0) bad("trailing bytes");
  for (size_t i = first; i < last; ++i) index.tiles[i] = std::move(entries[i - first]);
}

}  // namespace

ContainerIndex parse_index_directory(std::span<const uint8_t> bytes, uint64_t data_offset, uint64_t data_bytes, uint64_t blocks_offset,
                                     const std::string& where) {
  Directory d = parse_directory(bytes, data_offset, data_bytes, blocks_offset, where);
  if (d.consumed != bytes.size()) fail(ErrorKind::corrupt, where + ": index: trailing bytes (at index byte " + std::to_string(d.consumed) + ")");
  return std::move(d.index);
}

std::vector<uint8_t> serialize_index(const ContainerIndex& index) {
  IndexParts parts = serialize_parts(index);
  parts.index.insert(parts.index.end(), parts.blocks.begin(), parts.blocks.end());
  return std::move(parts.index);
}

ContainerIndex parse_index(std::span<const uint8_t> bytes, uint64_t data_offset, uint64_t data_bytes, const std::string& where) {
  if (data_offset + data_bytes < data_offset) fail(ErrorKind::corrupt, where + ": index: tile data out of range");
  // The blocks follow the index; their offsets are file offsets as if the index started right after the data.
  const uint64_t index_offset = data_offset + data_bytes;
  Directory d = parse_directory(bytes, data_offset, data_bytes, 0, where);
  const uint64_t blocks_bytes = bytes.size() - d.consumed;
  uint64_t listed = 0;
  for (TileBlock& b : d.index.blocks) {
    listed += b.bytes;
    b.offset += index_offset + d.consumed;
  }
  if (listed != blocks_bytes)
    fail(ErrorKind::corrupt, where + ": index: the blocks after it hold " + std::to_string(blocks_bytes) + " bytes, the directory lists " + std::to_string(listed));
  for (size_t b = 0; b < d.index.blocks.size(); ++b) {
    const uint64_t at = d.index.blocks[b].offset - index_offset;
    parse_block(bytes.subspan(at, d.index.blocks[b].bytes), d.index, b, d.error_scale, d.tile_node, where);
  }
  return std::move(d.index);
}

// --- writer

// The level segments of the tiles added so far, one temporary file per level.
struct ContainerWriter::Segments {
  explicit Segments(const std::string& output) : dir(parent_directory(output), ".ooc-levels-") {}
  ~Segments() {
    for (int fd : fds)
      if (fd >= 0) ::close(fd);
  }
  int fd(size_t k) {
    while (fds.size() <= k) {
      const std::string path = dir.file("level-" + std::to_string(fds.size()));
      const int f = ::open(path.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
      if (f < 0) fail(ErrorKind::io, path + ": cannot create: " + std::strerror(errno));
      fds.push_back(f);
      sizes.push_back(0);
    }
    return fds[k];
  }
  uint64_t append(size_t k, const uint8_t* data, size_t n) {
    const int f = fd(k);
    const uint64_t at = sizes[k];
    for (size_t done = 0; done < n;) {
      const ssize_t w = ::pwrite(f, data + done, n - done, static_cast<off_t>(at + done));
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) fail(ErrorKind::io, dir.path() + ": cannot write a level segment: " + std::strerror(errno));
      done += static_cast<size_t>(w);
    }
    sizes[k] += n;
    return at;
  }
  void read(size_t k, uint64_t at, uint8_t* out, size_t n) const {
    for (size_t done = 0; done < n;) {
      const ssize_t got = ::pread(fds[k], out + done, n - done, static_cast<off_t>(at + done));
      if (got < 0 && errno == EINTR) continue;
      if (got <= 0) fail(ErrorKind::io, dir.path() + ": cannot read a level segment back: " + std::strerror(errno));
      done += static_cast<size_t>(got);
    }
  }
  TempDir dir;
  std::vector<int> fds;
  std::vector<uint64_t> sizes;
};

ContainerWriter::ContainerWriter(const std::string& path) : file_(path), segments_(std::make_unique<Segments>(path)) {
  const std::vector<uint8_t> placeholder(kHeaderBytes, 0);
  file_.write(placeholder.data(), placeholder.size());
  page_.reserve(kPageBytes);
}

ContainerWriter::~ContainerWriter() = default;

void ContainerWriter::add_tile(uint32_t id, std::span<const uint8_t> bytes, TileEntry entry) {
  const std::string where = file_.final_path() + ": tile " + std::to_string(id) + ": ";
  if (entry.level_end.empty() || entry.level_end.size() > kMaxLevels + 1 || entry.level_end.back() != bytes.size() ||
      !std::is_sorted(entry.level_end.begin(), entry.level_end.end()))
    fail(ErrorKind::invalid_argument, where + "level ends do not match its bytes");
  if (entry.level_error.size() != entry.level_end.size() || entry.level_triangles.size() != entry.level_end.size())
    fail(ErrorKind::invalid_argument, where + "one error and one triangle count per level are needed");
  for (float e : entry.level_error)
    if (!(e >= 0) || !std::isfinite(e)) fail(ErrorKind::invalid_argument, where + "level errors must be finite and >= 0");
  for (uint64_t n : entry.level_triangles)
    if (n > kMaxTileTriangles) fail(ErrorKind::invalid_argument, where + "more than 2^60 triangles at a level");
  if (id == kNoTile) fail(ErrorKind::invalid_argument, where + "id out of range");
  std::lock_guard lock(mutex_);
  if (id < added_.size() && added_[id]) fail(ErrorKind::invalid_argument, where + "added twice");
  std::vector<uint64_t> at;
  uint32_t begin = 0;
  for (size_t k = 0; k < entry.level_end.size(); ++k) {
    at.push_back(segments_->append(k, bytes.data() + begin, entry.level_end[k] - begin));
    begin = entry.level_end[k];
  }
  if (tiles_.size() <= id) {
    tiles_.resize(id + 1);
    spilled_at_.resize(id + 1);
    added_.resize(id + 1, 0);
  }
  added_[id] = 1;
  entry.level_offset.clear();
  tiles_[id] = std::move(entry);
  spilled_at_[id] = std::move(at);
}

void ContainerWriter::write_data(const uint8_t* data, size_t n) {
  file_.write(data, n);
  // The page checksums, as the bytes go by.
  for (size_t done = 0; done < n;) {
    const size_t take = std::min<size_t>(kPageBytes - page_.size(), n - done);
    page_.insert(page_.end(), data + done, data + done + take);
    done += take;
    if (page_.size() == kPageBytes) {
      page_checksum_.push_back(page_checksum(page_));
      page_.clear();
    }
  }
}

void ContainerWriter::finish(ContainerIndex index) {
  std::lock_guard lock(mutex_);
  for (size_t i = 0; i < added_.size(); ++i)
    if (!added_[i]) fail(ErrorKind::invalid_argument, file_.final_path() + ": tile " + std::to_string(i) + " was never added");
  // The tile data, level-major (parse_index() derives the same offsets from the sizes).
  std::vector<uint8_t> buffer;
  for (size_t k = 0; k <= kMaxLevels; ++k)
    for (size_t id = 0; id < tiles_.size(); ++id) {
      TileEntry& t = tiles_[id];
      if (k >= t.level_end.size()) continue;
      const uint32_t size = t.level_end[k] - (k > 0 ? t.level_end[k - 1] : 0);
      buffer.resize(size);
      segments_->read(k, spilled_at_[id][k], buffer.data(), size);
      t.level_offset.push_back(file_.bytes_written());
      write_data(buffer.data(), size);
    }
  segments_.reset();  // the temporary files go
  if (!page_.empty()) {
    page_checksum_.push_back(page_checksum(page_));
    page_.clear();
  }
  index.tiles = tiles_;
  index.page_checksum = page_checksum_;
  for (const TileEntry& t : index.tiles)
    for (uint32_t n : t.neighbours)
      if (n != kNoTile && n >= index.tiles.size()) fail(ErrorKind::invalid_argument, file_.final_path() + ": a neighbour names tile " + std::to_string(n));
  for (const TreeEntry& n : index.tree) {
    for (uint32_t c : n.children)
      if (c == 0 || c >= index.tree.size()) fail(ErrorKind::invalid_argument, file_.final_path() + ": a tree node names child " + std::to_string(c));
    for (uint32_t t : n.tiles)
      if (t >= index.tiles.size()) fail(ErrorKind::invalid_argument, file_.final_path() + ": a tree node names tile " + std::to_string(t));
  }
  if ((index.flags & ~kKnownFlags) != 0)
    fail(ErrorKind::invalid_argument, file_.final_path() + ": unknown header flags " + std::to_string(index.flags));
  const IndexParts parts = serialize_parts(index);
  const std::vector<uint8_t>& bytes = parts.index;
  Header h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  h.major = kMajor;
  h.minor = kMinor;
  h.flags = index.flags;
  h.byte_order = kByteOrderMark;
  h.header_bytes = kHeaderBytes;
  h.page_bytes = kPageBytes;
  h.data_offset = kHeaderBytes;
  h.index_offset = file_.bytes_written();
  h.data_bytes = h.index_offset - h.data_offset;
  h.index_bytes = bytes.size();
  h.index_checksum = checksum64(bytes);
  h.file_bytes = h.index_offset + h.index_bytes + parts.blocks.size();
  for (int c = 0; c < 3; ++c) {
    h.lattice_origin[c] = index.lattice_origin[c];
    h.box_lo[c] = index.box.lo[c];
    h.box_hi[c] = index.box.hi[c];
  }
  h.lattice_step = index.lattice_step;
  file_.write(bytes.data(), bytes.size());
  file_.write(parts.blocks.data(), parts.blocks.size());
  h.header_checksum = checksum_of_header(reinterpret_cast<const uint8_t*>(&h), kHeaderBytes);
  file_.write_at(0, &h, sizeof h);
  file_.commit();
}

// --- reader

std::unique_ptr<Container> Container::open(const std::string& path, std::shared_ptr<PageCache> cache, TileEntries entries) {
  std::unique_ptr<Container> c(new Container());
  c->path_ = path;
  c->fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (c->fd_ < 0) fail(ErrorKind::io, path + ": cannot open: " + std::strerror(errno));
  struct stat st {};
  if (::fstat(c->fd_, &st) != 0) fail(ErrorKind::io, path + ": cannot stat: " + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) fail(ErrorKind::format, path + ": not a regular file");
  c->file_bytes_ = static_cast<uint64_t>(st.st_size);
  constexpr uint64_t kIdentBytes = offsetof(Header, flags);
  if (c->file_bytes_ < kIdentBytes) fail(ErrorKind::format, path + ": not an ooc container (" + std::to_string(c->file_bytes_) + " bytes, shorter than the header)");
  std::vector<uint8_t> head(std::min<uint64_t>(c->file_bytes_, kHeaderBytes));
  c->read_at(0, head.data(), head.size());
  Header h{};
  std::memcpy(&h, head.data(), std::min<size_t>(head.size(), sizeof h));
  if (std::memcmp(h.magic, kMagic, sizeof kMagic) != 0) fail(ErrorKind::format, path + ": not an ooc container (bad magic)");
  // The version first: another major version may lay its header out differently.
  if (h.major != kMajor)
    fail(ErrorKind::unsupported, path + ": container version " + std::to_string(h.major) + "." + std::to_string(h.minor) + " (this build reads " +
                                     std::to_string(kMajor) + ".x" + (h.major < kMajor ? "; rebuild it from its mesh with this ooc-build" : "") +
                                     ")");
  if (c->file_bytes_ < kHeaderBytes) fail(ErrorKind::corrupt, path + ": truncated inside the header (" + std::to_string(c->file_bytes_) + " bytes)");
  if (h.byte_order != kByteOrderMark) fail(ErrorKind::corrupt, path + ": bad byte-order mark (not a little-endian container, or a corrupt header)");
  if (h.header_bytes < kHeaderBytes || h.header_bytes > kMaxHeaderBytes || h.header_bytes > c->file_bytes_)
    fail(ErrorKind::corrupt, path + ": bad header size " + std::to_string(h.header_bytes));
  if (h.header_bytes > head.size()) {  // a later minor version's longer header
    head.resize(h.header_bytes);
    c->read_at(kHeaderBytes, head.data() + kHeaderBytes, h.header_bytes - kHeaderBytes);
  }
  uint64_t stored_checksum = 0;
  std::memcpy(&stored_checksum, head.data() + h.header_bytes - 8, 8);
  if (stored_checksum != checksum_of_header(head.data(), h.header_bytes)) fail(ErrorKind::corrupt, path + ": header checksum mismatch");
  if ((h.flags & ~kKnownFlags) != 0) fail(ErrorKind::unsupported, path + ": unknown header flags " + std::to_string(h.flags));
  if (h.page_bytes != kPageBytes) fail(ErrorKind::unsupported, path + ": page size " + std::to_string(h.page_bytes) + " (this build reads " + std::to_string(kPageBytes) + ")");
  if (h.file_bytes != c->file_bytes_)
    fail(ErrorKind::corrupt, path + ": truncated or extended: the header says " + std::to_string(h.file_bytes) + " bytes, the file has " + std::to_string(c->file_bytes_));
  if (h.data_offset != h.header_bytes || h.data_bytes > h.file_bytes - h.data_offset || h.index_offset != h.data_offset + h.data_bytes ||
      h.index_bytes > h.file_bytes - h.index_offset)
    fail(ErrorKind::corrupt, path + ": tile data or index position out of range");
  std::vector<uint8_t> index(h.index_bytes);
  c->read_at(h.index_offset, index.data(), index.size());
  if (checksum64(index) != h.index_checksum) fail(ErrorKind::corrupt, path + ": index checksum mismatch");
  const uint64_t blocks_offset = h.index_offset + h.index_bytes;
  Directory d = parse_directory(index, h.data_offset, h.data_bytes, blocks_offset, path);
  if (d.consumed != index.size()) fail(ErrorKind::corrupt, path + ": index: trailing bytes (at index byte " + std::to_string(d.consumed) + ")");
  const uint64_t blocks_end = d.index.blocks.empty() ? blocks_offset : d.index.blocks.back().offset + d.index.blocks.back().bytes;
  if (blocks_end != h.file_bytes)
    fail(ErrorKind::corrupt, path + ": the tile blocks end at byte " + std::to_string(blocks_end) + ", the file at " + std::to_string(h.file_bytes));
  c->index_ = std::move(d.index);
  c->error_scale_ = d.error_scale;
  c->tile_node_ = std::move(d.tile_node);
  c->block_once_ = std::make_unique<std::once_flag[]>(c->index_.blocks.size());
  c->block_loaded_ = std::make_unique<std::atomic<bool>[]>(c->index_.blocks.size());
  c->index_.flags = h.flags;
  for (int k = 0; k < 3; ++k) {
    c->index_.lattice_origin[k] = h.lattice_origin[k];
    c->index_.box.lo[k] = h.box_lo[k];
    c->index_.box.hi[k] = h.box_hi[k];
  }
  c->index_.lattice_step = h.lattice_step;
  c->major_ = h.major;
  c->minor_ = h.minor;
  c->data_offset_ = h.data_offset;
  c->data_bytes_ = h.data_bytes;
  c->cache_ = std::move(cache);
  if (c->cache_) c->cache_id_ = c->cache_->new_owner();
  if (entries == TileEntries::all) c->load_all_tiles();
  return c;
}

bool is_container_file(const std::string& path) {
  char magic[sizeof kMagic] = {};
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return false;
  const bool read = std::fread(magic, 1, sizeof magic, f) == sizeof magic;
  std::fclose(f);
  return read && std::memcmp(magic, kMagic, sizeof kMagic) == 0;
}

void Container::load_block(size_t block) const {
  std::call_once(block_once_[block], [&] {
    const TileBlock& b = index_.blocks[block];
    std::vector<uint8_t> bytes(b.bytes);
    read_at(b.offset, bytes.data(), bytes.size());
    install_block(block, bytes);
  });
}

void Container::install_block(size_t block, std::span<const uint8_t> bytes) const {
  parse_block(bytes, index_, block, error_scale_, tile_node_, path_);
  block_loaded_[block].store(true, std::memory_order_release);
}

const TileEntry& Container::tile(uint32_t tile) const {
  if (tile >= index_.tiles.size()) fail(ErrorKind::invalid_argument, path_ + ": no tile " + std::to_string(tile));
  load_block(tile / index_.block_tiles);
  return index_.tiles[tile];
}

void Container::load_tiles(std::span<const uint32_t> tiles) const {
  for (uint32_t t : tiles)
    if (t < index_.tiles.size()) load_block(t / index_.block_tiles);
}

void Container::load_all_tiles() const {
  // One read for all the blocks that are not in memory yet (they lie together at the end of the file).
  const size_t n = index_.blocks.size();
  size_t first = 0;
  while (first < n && block_loaded_[first].load(std::memory_order_acquire)) ++first;
  if (first == n) return;
  const uint64_t begin = index_.blocks[first].offset, end = index_.blocks.back().offset + index_.blocks.back().bytes;
  std::vector<uint8_t> bytes(end - begin);
  read_at(begin, bytes.data(), bytes.size());
  for (size_t b = first; b < n; ++b)
    std::call_once(block_once_[b], [&] {
      const TileBlock& block = index_.blocks[b];
      install_block(b, std::span<const uint8_t>(bytes).subspan(block.offset - begin, block.bytes));
    });
}

bool Container::tile_loaded(uint32_t tile) const {
  return tile < index_.tiles.size() && block_loaded_[tile / index_.block_tiles].load(std::memory_order_acquire);
}

Container::~Container() {
  if (fd_ >= 0) ::close(fd_);
}

void Container::read_at(uint64_t offset, void* data, size_t n) const {
  auto* p = static_cast<uint8_t*>(data);
  bytes_read_ += n;
  while (n > 0) {
    const ssize_t got = ::pread(fd_, p, n, static_cast<off_t>(offset));
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) fail(ErrorKind::io, path_ + ": read failed at byte " + std::to_string(offset) + ": " + std::strerror(errno));
    if (got == 0) fail(ErrorKind::corrupt, path_ + ": unexpected end of file at byte " + std::to_string(offset));
    p += got;
    n -= static_cast<size_t>(got);
    offset += static_cast<uint64_t>(got);
  }
}

uint64_t Container::bytes_read() const { return bytes_read_.load(); }

std::vector<uint8_t> Container::load_page(uint64_t page, uint32_t tile) const {
  const uint64_t begin = page * kPageBytes;
  std::vector<uint8_t> bytes(std::min<uint64_t>(kPageBytes, data_bytes_ - begin));
  read_at(data_offset_ + begin, bytes.data(), bytes.size());
  if (page_checksum(bytes) != index_.page_checksum[page])
    fail(ErrorKind::corrupt, path_ + ": page " + std::to_string(page) + " (file bytes " + std::to_string(data_offset_ + begin) + ".." +
                                 std::to_string(data_offset_ + begin + bytes.size() - 1) + ", in tile " + std::to_string(tile) + "): checksum mismatch");
  return bytes;
}

std::shared_ptr<const std::vector<uint8_t>> Container::page(uint64_t page, uint32_t tile) const {
  if (cache_) return cache_->get(cache_id_, page, [&] { return load_page(page, tile); });
  return std::make_shared<const std::vector<uint8_t>>(load_page(page, tile));
}

std::vector<uint8_t> Container::read_levels(uint32_t tile, int level) const {
  const TileEntry& t = this->tile(tile);
  const int k = std::clamp(level, 0, t.levels());
  return read_prefix(tile, t.level_end[static_cast<size_t>(k)]);
}

std::vector<uint8_t> Container::read_prefix(uint32_t tile, uint64_t bytes) const {
  const TileEntry& t = this->tile(tile);
  std::vector<uint8_t> out(std::min<uint64_t>(bytes, t.bytes()));
  // Level by level: each segment from its region, through its pages.
  uint64_t level_begin = 0;
  for (size_t k = 0; k < t.level_end.size() && level_begin < out.size(); ++k) {
    const uint64_t level_size = t.level_end[k] - level_begin, take = std::min<uint64_t>(level_size, out.size() - level_begin);
    const uint64_t begin = t.level_offset[k] - data_offset_, end = begin + take;
    for (uint64_t p = begin / kPageBytes; p * kPageBytes < end; ++p) {
      const auto data = page(p, tile);
      const uint64_t from = std::max(begin, p * kPageBytes), to = std::min(end, p * kPageBytes + data->size());
      std::memcpy(out.data() + level_begin + (from - begin), data->data() + (from - p * kPageBytes), to - from);
    }
    level_begin = t.level_end[k];
  }
  return out;
}

void Container::prefetch(uint32_t tile, int level) const {
  if (tile >= index_.tiles.size()) return;
  const TileEntry& t = this->tile(tile);
  uint32_t begin = 0;
  for (size_t k = 0; k <= static_cast<size_t>(std::clamp(level, 0, t.levels())); ++k) {
    const uint64_t first = (t.level_offset[k] - data_offset_) / kPageBytes * kPageBytes + data_offset_;
    const uint64_t end = t.level_offset[k] + (t.level_end[k] - begin);
    ::posix_fadvise(fd_, static_cast<off_t>(first), static_cast<off_t>(end - first), POSIX_FADV_WILLNEED);
    begin = t.level_end[k];
  }
}

}  // namespace ooc
