#include "ooc/container.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>

#include "ooc/bytes.h"
#include "ooc/error.h"
#include "ooc/page_cache.h"

namespace ooc {

namespace {

constexpr char kMagic[8] = {'O', 'O', 'C', 'T', 'I', 'L', 'E', 'S'};
// 4.0: the compact index (boxes relative to their node, 16-bit level errors, triangle counts and ids
// as differences); 3.0: the butterfly's wing vertices (2.x tiles were coded with a predictor that took
// the edge's own triangles for its wings); 2.1 had defined kFlagCodecExtension, which 3.0 keeps.
constexpr uint16_t kMajor = 4;
constexpr uint16_t kMinor = 0;
constexpr uint32_t kByteOrderMark = 0x01020304;  // 04 03 02 01 in a little-endian file
constexpr uint32_t kKnownFlags = kFlagCodecExtension;
constexpr uint32_t kHeaderBytes = 168;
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

std::vector<uint8_t> serialize_index(const ContainerIndex& index) {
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
  for (const TileEntry& t : index.tiles)
    for (float e : t.level_error) error_scale = std::max(error_scale, e);

  std::vector<uint8_t> out;
  ByteWriter w(out);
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
  for (size_t i = 0; i < index.tiles.size(); ++i) {
    const TileEntry& t = index.tiles[i];
    // The level count, and in its low bit whether the triangle counts quadruple (ooc-build's always
    // do): then only level 0's count follows.
    bool quadruple = true;
    for (size_t k = 1; k < t.level_triangles.size(); ++k) quadruple &= t.level_triangles[k] == 4 * t.level_triangles[k - 1];
    w.varint(2 * uint64_t{t.level_end.size()} + (quadruple ? 1 : 0));
    uint32_t previous = 0;
    for (uint32_t e : t.level_end) {
      w.varint(e - previous);
      previous = e;
    }
    for (float e : t.level_error) w.put(code_of_error(error_scale, e));
    for (size_t k = 0; k < t.level_triangles.size(); ++k)
      if (k == 0) w.varint(t.level_triangles[0]);
      else if (!quadruple) w.svarint(static_cast<int64_t>(t.level_triangles[k] - 4 * t.level_triangles[k - 1]));
    put_box(w, t.box, tile_node[i] == kNoTile ? nullptr : &node_box[tile_node[i]]);
    w.varint(t.neighbours.size());
    for (uint32_t n : t.neighbours) {
      if (n == kNoTile) {
        w.varint(0);
        continue;
      }
      w.varint(zigzag(int64_t{n} - int64_t(i)) + 1);
    }
  }
  w.varint(index.page_checksum.size());
  for (uint32_t c : index.page_checksum) w.put(c);
  return out;
}

ContainerIndex parse_index(std::span<const uint8_t> bytes, uint64_t data_offset, uint64_t data_bytes, const std::string& where) {
  ByteReader r(bytes);
  auto bad = [&](const std::string& what) -> void {
    fail(ErrorKind::corrupt, where + ": index: " + what + " (at index byte " + std::to_string(r.position()) + ")");
  };
  auto count = [&](uint64_t limit, const char* what) {
    uint64_t n = 0;
    if (!r.varint(n)) bad(std::string("truncated ") + what);
    if (n > limit || n > r.remaining() + 1) bad(std::string(what) + " out of range");
    return n;
  };
  // A difference, refused beyond +-limit (so that sums of it cannot overflow).
  auto signed_value = [&](int64_t limit, const char* what) {
    int64_t v = 0;
    if (!r.svarint(v)) bad(std::string("truncated ") + what);
    if (v < -limit || v > limit) bad(std::string(what) + " out of range");
    return v;
  };
  auto stored_box = [&](StoredBox& b) {
    if (!r.get(b.kind)) bad("truncated box");
    if (b.kind == kBoxRelative) {
      for (uint8_t& q : b.q)
        if (!r.get(q)) bad("truncated box");
      for (int c = 0; c < 3; ++c)
        if (b.q[c] > b.q[3 + c]) bad("bad box (lo above hi)");
    } else if (b.kind == kBoxExplicit) {
      for (float& f : b.f)
        if (!r.get(f)) bad("truncated box");
    } else if (b.kind != kBoxEmpty) {
      bad("bad box kind " + std::to_string(b.kind));
    }
  };
  auto resolve = [&](const StoredBox& b, const Box3* reference, const std::string& what) {
    Box3 out;
    if (b.kind == kBoxExplicit) {
      for (int c = 0; c < 3; ++c) {
        out.lo[c] = b.f[c];
        out.hi[c] = b.f[3 + c];
      }
    } else if (b.kind == kBoxRelative) {
      if (!usable_reference(reference)) bad(what + ": a box relative to no usable box");
      for (int c = 0; c < 3; ++c) {
        out.lo[c] = box_step(*reference, c, b.q[c]);
        out.hi[c] = box_step(*reference, c, b.q[3 + c]);
      }
    }
    return out;
  };
  ContainerIndex index;
  if (!r.varint(index.input_vertices) || !r.varint(index.input_triangles)) bad("truncated model block");
  const uint64_t params = count(1u << 24, "codec parameter size");
  index.codec_params.assign(r.rest().begin(), r.rest().begin() + static_cast<std::ptrdiff_t>(std::min<uint64_t>(params, r.remaining())));
  if (!r.skip(params)) bad("truncated codec parameters");
  float error_scale = 0;
  if (!r.get(error_scale)) bad("truncated error scale");
  if (!(error_scale >= 0) || !std::isfinite(error_scale)) bad("bad error scale");
  const uint64_t nodes = count(1u << 26, "tree node count");
  index.tree.resize(nodes);
  std::vector<StoredBox> node_boxes(nodes);
  int64_t previous_tile = -1;
  for (uint32_t i = 0; i < nodes; ++i) {
    TreeEntry& n = index.tree[i];
    stored_box(node_boxes[i]);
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
    index.tree[n].box = resolve(node_boxes[n], ref == kNoTile ? nullptr : &index.tree[ref].box, "node " + std::to_string(n));
  }

  const uint64_t tiles = count(1u << 30, "tile count");
  index.tiles.resize(tiles);
  for (const TreeEntry& n : index.tree)
    for (uint32_t t : n.tiles)
      if (t >= tiles) bad("a tree node names tile " + std::to_string(t) + " of " + std::to_string(tiles));
  const std::vector<uint32_t> tile_node = tile_reference_nodes(index.tree, tiles);
  const uint64_t data_end = data_offset + data_bytes;
  if (data_end < data_offset) bad("tile data out of range");
  for (size_t i = 0; i < tiles; ++i) {
    TileEntry& t = index.tiles[i];
    const std::string name = "tile " + std::to_string(i);
    const uint64_t levels_and_flag = count(2 * kMaxLevels + 3, "tile level count");
    const uint64_t levels = levels_and_flag >> 1;
    const bool quadruple = (levels_and_flag & 1) != 0;
    if (levels == 0) bad(name + " has no levels");
    uint64_t end = 0;
    for (uint64_t k = 0; k < levels; ++k) {
      uint64_t size = 0;
      if (!r.varint(size)) bad("truncated level sizes");
      end += size;
      if (end > UINT32_MAX) bad(name + " is too large");
      t.level_end.push_back(static_cast<uint32_t>(end));
    }
    t.level_error.resize(levels);
    for (float& e : t.level_error) {
      uint16_t code = 0;
      if (!r.get(code)) bad("truncated level errors");
      e = error_of_code(error_scale, code);
      if (!std::isfinite(e)) bad(name + ": bad level error");
    }
    t.level_triangles.resize(levels);
    for (size_t k = 0; k < levels; ++k) {
      if (k == 0) {
        if (!r.varint(t.level_triangles[0])) bad("truncated level triangle count");
      } else {
        const auto four = static_cast<int64_t>(4 * t.level_triangles[k - 1]);  // <= 2^62, checked below
        t.level_triangles[k] = static_cast<uint64_t>(four + (quadruple ? 0 : signed_value((int64_t{1} << 62) - 1, "level triangle count")));
      }
      if (t.level_triangles[k] > kMaxTileTriangles) bad(name + ": level triangle count out of range");
    }
    StoredBox b;
    stored_box(b);
    t.box = resolve(b, tile_node[i] == kNoTile ? nullptr : &index.tree[tile_node[i]].box, name);
    const uint64_t slots = count(1u << 20, "slot count");
    for (uint64_t s = 0; s < slots; ++s) {
      uint64_t v = 0;
      if (!r.varint(v)) bad("truncated neighbour");
      if (v == 0) {
        t.neighbours.push_back(kNoTile);
        continue;
      }
      const int64_t n = int64_t(i) + unzigzag(v - 1);
      if (n < 0 || uint64_t(n) >= tiles) bad("neighbour out of range");
      t.neighbours.push_back(static_cast<uint32_t>(n));
    }
  }
  // Where the segments lie: level-major, tiles in id order within a level; they must fill the data.
  uint64_t at = data_offset;
  for (size_t k = 0; k <= kMaxLevels; ++k)
    for (size_t i = 0; i < tiles; ++i) {
      TileEntry& t = index.tiles[i];
      if (k >= t.level_end.size()) continue;
      const uint64_t size = t.level_end[k] - (k > 0 ? t.level_end[k - 1] : 0);
      t.level_offset.push_back(at);
      at += size;
      if (at > data_end) bad("tile " + std::to_string(i) + " level " + std::to_string(k) + " lies outside the tile data");
    }
  if (at != data_end) bad("the tile data holds " + std::to_string(data_bytes) + " bytes, the levels " + std::to_string(at - data_offset));
  const uint64_t pages = count(uint64_t{1} << 40, "page count");
  if (pages != pages_for(data_bytes)) bad(std::to_string(pages) + " page checksums for " + std::to_string(pages_for(data_bytes)) + " pages");
  index.page_checksum.resize(pages);
  for (uint32_t& c : index.page_checksum)
    if (!r.get(c)) bad("truncated page checksums");
  if (r.remaining() != 0) bad("trailing bytes");
  return index;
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
  const std::vector<uint8_t> bytes = serialize_index(index);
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
  h.file_bytes = h.index_offset + h.index_bytes;
  for (int c = 0; c < 3; ++c) {
    h.lattice_origin[c] = index.lattice_origin[c];
    h.box_lo[c] = index.box.lo[c];
    h.box_hi[c] = index.box.hi[c];
  }
  h.lattice_step = index.lattice_step;
  file_.write(bytes.data(), bytes.size());
  h.header_checksum = checksum_of_header(reinterpret_cast<const uint8_t*>(&h), kHeaderBytes);
  file_.write_at(0, &h, sizeof h);
  file_.commit();
}

// --- reader

std::unique_ptr<Container> Container::open(const std::string& path, std::shared_ptr<PageCache> cache) {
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
      h.index_bytes != h.file_bytes - h.index_offset)
    fail(ErrorKind::corrupt, path + ": tile data or index position out of range");
  std::vector<uint8_t> index(h.index_bytes);
  c->read_at(h.index_offset, index.data(), index.size());
  if (checksum64(index) != h.index_checksum) fail(ErrorKind::corrupt, path + ": index checksum mismatch");
  c->index_ = parse_index(index, h.data_offset, h.data_bytes, path);
  c->index_.flags = h.flags;
  for (int k = 0; k < 3; ++k) {
    c->index_.lattice_origin[k] = h.lattice_origin[k];
    c->index_.box.lo[k] = h.box_lo[k];
    c->index_.box.hi[k] = h.box_hi[k];
  }
  c->index_.lattice_step = h.lattice_step;
  c->data_offset_ = h.data_offset;
  c->data_bytes_ = h.data_bytes;
  c->cache_ = std::move(cache);
  if (c->cache_) c->cache_id_ = c->cache_->new_owner();
  return c;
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
  if (tile >= index_.tiles.size()) fail(ErrorKind::invalid_argument, path_ + ": no tile " + std::to_string(tile));
  const TileEntry& t = index_.tiles[tile];
  const int k = std::clamp(level, 0, t.levels());
  return read_prefix(tile, t.level_end[static_cast<size_t>(k)]);
}

std::vector<uint8_t> Container::read_prefix(uint32_t tile, uint64_t bytes) const {
  if (tile >= index_.tiles.size()) fail(ErrorKind::invalid_argument, path_ + ": no tile " + std::to_string(tile));
  const TileEntry& t = index_.tiles[tile];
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
  const TileEntry& t = index_.tiles[tile];
  uint32_t begin = 0;
  for (size_t k = 0; k <= static_cast<size_t>(std::clamp(level, 0, t.levels())); ++k) {
    const uint64_t first = (t.level_offset[k] - data_offset_) / kPageBytes * kPageBytes + data_offset_;
    const uint64_t end = t.level_offset[k] + (t.level_end[k] - begin);
    ::posix_fadvise(fd_, static_cast<off_t>(first), static_cast<off_t>(end - first), POSIX_FADV_WILLNEED);
    begin = t.level_end[k];
  }
}

}  // namespace ooc
