#include "kernels/batch_decoder.h"

#include <malloc.h>
#include <sys/resource.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <cstring>
#include <unordered_map>

#include "codec/coefficient_coder.h"
#include "codec/model_remesh.h"
#include "codec/quantizer.h"
#include "codec/wavelet.h"
#include "ooc/error.h"

namespace ooc::kernels {

namespace {

using codec::ButterflyWavelet;

struct ParsedTile {
  codec::TileLayout layout;
  std::vector<ButterflyWavelet::Level> tables;
};

// With OOC_PROFILE_PLAN set, prints the time of each stage of a step to stderr, with its page faults and
// the heap in use after it.
class StageClock {
 public:
  explicit StageClock(const char* what) : what_(what), on_(std::getenv("OOC_PROFILE_PLAN") != nullptr), t_(now()), faults_(on_ ? faults() : 0) {}
  void lap(const char* stage) {
    if (!on_) return;
    const double t = now();
    const long f = faults();
    const struct mallinfo2 heap = mallinfo2();  // the main arena's blocks in use (the plan's tables)
    std::fprintf(stderr, "%s: %s %.4f s (%ld page faults, %.1f MB of heap in use)\n", what_, stage, t - t_, f - faults_, double(heap.uordblks) / 1e6);
    t_ = t;
    faults_ = f;
  }

 private:
  static double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
  // The process's minor page faults so far (first touches of memory: most of the plan's cost here).
  static long faults() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return u.ru_minflt;
  }
  const char* what_;
  bool on_;
  double t_;
  long faults_;
};

// The level of every vertex of a mesh (level_end is ascending).
int level_of(const codec::SemiRegularMesh& m, uint32_t v) {
  return static_cast<int>(std::upper_bound(m.level_end.begin(), m.level_end.end(), v) - m.level_end.begin());
}

}  // namespace

BatchPlan BatchPlan::build(const std::vector<TileRequest>& tiles, const codec::CodingParams& params, const std::string& where) {
  const size_t n = tiles.size();
  StageClock clock("plan");
  std::vector<ParsedTile> parsed(n);
  tbb::parallel_for(size_t{0}, n, [&](size_t i) {
    std::string why;
    if (!codec::parse_tile(tiles[i].bytes, params, tiles[i].max_level, parsed[i].layout, &why, codec::Positions::none))
      fail(ErrorKind::corrupt, where + ": tile " + std::to_string(tiles[i].tile) + ": " + why);
  });
  clock.lap("parse and subdivide");
  tbb::parallel_for(size_t{0}, n, [&](size_t i) {
    // parse_tile()'s meshes are subdivide()'s: their stencils need no layout check.
    ButterflyWavelet wavelet(parsed[i].layout.mesh, ButterflyWavelet::kUpdateWeight, ButterflyWavelet::Stencils::closed_form_of_subdivide);
    parsed[i].tables = wavelet.release_tables();
  });
  clock.lap("stencils");

  BatchPlan p;
  p.quantizer = params.quantizer;
  uint64_t vertices = 0, triangles = 0, bytes = 0;
  std::vector<uint64_t> byte_begin(n);
  std::unordered_map<uint32_t, size_t> batch_index;
  p.vertex_begin.push_back(0);
  p.triangle_begin.push_back(0);
  for (size_t i = 0; i < n; ++i) {
    const codec::TileLayout& l = parsed[i].layout;
    byte_begin[i] = bytes;
    bytes += tiles[i].bytes.size();
    vertices += l.mesh.parents.size();
    triangles += l.mesh.faces.back().size();
    if (vertices >= (uint64_t{1} << 31) || triangles >= (uint64_t{1} << 31) || bytes >= (uint64_t{1} << 32))
      fail(ErrorKind::invalid_argument, where + ": a decoding batch is limited to 2^31 vertices and triangles and 4 GiB of streams");
    p.vertex_begin.push_back(static_cast<uint32_t>(vertices));
    p.triangle_begin.push_back(static_cast<uint32_t>(triangles));
    p.tile_ids.push_back(tiles[i].tile);
    p.shown_level.push_back(l.shown_level);
    p.complete_levels.push_back(l.complete_levels);
    p.levels = std::max(p.levels, l.shown_level);
    batch_index.emplace(tiles[i].tile, i);
  }
  p.bytes.reserve(bytes);
  for (const TileRequest& t : tiles) p.bytes.insert(p.bytes.end(), t.bytes.begin(), t.bytes.end());

  // Per vertex.
  std::vector<uint32_t> base_begin(n + 1, 0);
  for (size_t i = 0; i < n; ++i) base_begin[i + 1] = base_begin[i] + parsed[i].layout.mesh.level_end[0];
  p.base_vertex.resize(base_begin[n]);
  p.base_xyz.resize(3 * size_t{base_begin[n]});
  p.context_parents.resize(2 * vertices);
  p.context_earlier.resize(vertices);
  p.curve.resize(vertices);
  tbb::parallel_for(size_t{0}, n, [&](size_t i) {
    const codec::TileLayout& l = parsed[i].layout;
    const uint32_t begin = p.vertex_begin[i], n0 = l.mesh.level_end[0];
    for (uint32_t v = 0; v < n0; ++v) {
      p.base_vertex[base_begin[i] + v] = begin + v;
      for (int c = 0; c < 3; ++c) p.base_xyz[3 * size_t{base_begin[i] + v} + static_cast<size_t>(c)] = l.base_positions[v][c];
    }
    for (uint32_t v = 0; v < l.mesh.parents.size(); ++v) {
      p.curve[begin + v] = l.mesh.curve[v] >= 0 ? 1 : 0;
      if (v < n0) {
        p.context_parents[2 * (begin + v)] = p.context_parents[2 * (begin + v) + 1] = -1;
        continue;
      }
      for (int j = 0; j < 2; ++j) {
        const uint32_t parent = l.mesh.parents[v][static_cast<size_t>(j)];
        p.context_parents[2 * (begin + v) + static_cast<uint32_t>(j)] = parent >= n0 ? static_cast<int32_t>(begin + parent) : -1;
      }
    }
    codec::EarlierNeighbours* earlier = p.context_earlier.data() + begin;
    std::fill(earlier, earlier + n0, codec::kNoNeighbours);
    for (int k = 1; k <= l.shown_level; ++k) {
      // A level that codes nothing (every subband dropped, as the fine levels of smooth surfaces at
      // modest rates) needs no contexts; its entries are never read.
      if (!l.codes(k)) continue;
      const uint32_t first = l.mesh.level_end[static_cast<size_t>(k - 1)];
      codec::earlier_neighbours(l.mesh, k, std::span<codec::EarlierNeighbours>(earlier + first, l.mesh.level_end[static_cast<size_t>(k)] - first));
    }
  });

  clock.lap("per vertex");
  // Per level, tiles in batch order: every (level, tile) block's place from counts, then the blocks
  // filled in parallel.
  struct Block {
    size_t chunks = 0, odd = 0, terms = 0, weights = 0, groups = 0, updates = 0;
  };
  const auto levels = static_cast<size_t>(p.levels);
  std::vector<Block> count(levels * n), at(levels * n);
  tbb::parallel_for(size_t{0}, n, [&](size_t i) {
    const codec::TileLayout& l = parsed[i].layout;
    for (size_t kk = 0; kk < static_cast<size_t>(l.shown_level); ++kk) {
      const ButterflyWavelet::Level& L = parsed[i].tables[kk];
      Block& c = count[kk * n + i];
      c.chunks = l.chunks[kk].size();
      c.odd = L.odd.size();
      c.terms = L.term_vertex.size();
      c.weights = L.weights.size();
      c.groups = L.update_vertex.size();
      c.updates = L.update_odd.size();
    }
  });
  Block total;
  p.chunk_begin.push_back(0);
  p.odd_begin.push_back(0);
  p.update_begin.push_back(0);
  for (size_t kk = 0; kk < levels; ++kk) {
    for (size_t i = 0; i < n; ++i) {
      at[kk * n + i] = total;
      const Block& c = count[kk * n + i];
      total.chunks += c.chunks;
      total.odd += c.odd;
      total.terms += c.terms;
      total.weights += c.weights;
      total.groups += c.groups;
      total.updates += c.updates;
    }
    p.chunk_begin.push_back(static_cast<uint32_t>(total.chunks));
    p.odd_begin.push_back(static_cast<uint32_t>(total.odd));
    p.update_begin.push_back(static_cast<uint32_t>(total.groups));
  }
  if (total.terms >= (uint64_t{1} << 31) || total.updates >= (uint64_t{1} << 32) || total.weights >= (uint64_t{1} << 31) ||
      2 * levels * n >= (uint64_t{1} << 31))
    fail(ErrorKind::invalid_argument, where + ": a decoding batch is limited to 2^31 stencil terms");
  p.chunks.resize(4 * total.chunks);
  p.odd.resize(BatchPlan::kOddFields * total.odd);
  p.term_vertex.resize(total.terms);
  p.weights.resize(total.weights);
  p.step_sets.assign(3 * 2 * levels * n, 0.0);
  p.update_groups.resize(3 * total.groups);
  p.update_weight.resize(total.groups);
  p.update_odd.resize(total.updates);
  tbb::parallel_for(size_t{0}, levels * n, [&](size_t block) {
    const size_t kk = block / n, i = block % n;
    const codec::TileLayout& l = parsed[i].layout;
    if (kk >= static_cast<size_t>(l.shown_level)) return;
    const uint32_t begin = p.vertex_begin[i];
    const Block& o0 = at[block];
    uint32_t* chunk = p.chunks.data() + 4 * o0.chunks;
    for (const codec::TileLayout::Chunk& c : l.chunks[kk]) {
      const uint32_t mask = uint32_t{c.mask.interior} | (uint32_t{c.mask.curve} << 3) | (uint32_t{c.mask.lattice} << 6);
      *chunk++ = static_cast<uint32_t>(byte_begin[i] + c.byte_offset);
      *chunk++ = c.bytes;
      *chunk++ = begin + c.first_vertex;
      *chunk++ = c.vertices | (mask << 16) | (uint32_t{c.complete} << 24);
    }
    // Step sets 2 block (interior) and 2 block + 1 (curve).
    for (size_t cv = 0; cv < 2; ++cv)
      for (size_t c = 0; c < 3; ++c) p.step_sets[3 * (2 * block + cv) + c] = l.steps[kk][cv][c];
    const ButterflyWavelet::Level& L = parsed[i].tables[kk];
    const auto first_odd = static_cast<uint32_t>(o0.odd);
    const auto first_term = static_cast<uint32_t>(o0.terms), first_weight = static_cast<uint32_t>(o0.weights);
    int32_t* odd = p.odd.data() + BatchPlan::kOddFields * o0.odd;
    for (const ButterflyWavelet::Odd& o : L.odd) {
      *odd++ = static_cast<int32_t>(begin + o.vertex);
      *odd++ = static_cast<int32_t>(begin + o.a);
      *odd++ = static_cast<int32_t>(begin + o.b);
      *odd++ = o.c >= 0 ? static_cast<int32_t>(begin + static_cast<uint32_t>(o.c)) : -1;
      *odd++ = o.d >= 0 ? static_cast<int32_t>(begin + static_cast<uint32_t>(o.d)) : -1;
      *odd++ = o.curve ? 1 : 0;
      *odd++ = static_cast<int32_t>(first_term + o.first);
      *odd++ = static_cast<int32_t>(o.count);
      *odd++ = static_cast<int32_t>(first_weight + o.weights);
      *odd++ = static_cast<int32_t>(2 * block + (o.curve ? 1 : 0));
    }
    uint32_t* terms = p.term_vertex.data() + o0.terms;
    for (uint32_t t : L.term_vertex) *terms++ = begin + t;
    std::copy(L.weights.begin(), L.weights.end(), p.weights.begin() + static_cast<std::ptrdiff_t>(o0.weights));
    uint32_t* group = p.update_groups.data() + 3 * o0.groups;
    for (size_t g = 0; g < L.update_vertex.size(); ++g) {
      *group++ = begin + L.update_vertex[g];
      *group++ = static_cast<uint32_t>(o0.updates + L.update_begin[g]);
      *group++ = L.update_begin[g + 1] - L.update_begin[g];
      p.update_weight[o0.groups + g] = L.update_weight[g];
    }
    uint32_t* update = p.update_odd.data() + o0.updates;
    for (uint32_t u : L.update_odd) *update++ = first_odd + u;
  });

  clock.lap("per level tables");
  // Seams (decode_model's rule): a curve vertex whose neighbour across shows fewer complete levels takes
  // its position at the level both have complete, and finer ones the midpoint of their parents.
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> snaps(static_cast<size_t>(p.levels) + 1);
  uint32_t slots = 0;
  p.seam_begin.push_back(0);
  for (size_t i = 0; i < n; ++i) {
    const codec::SemiRegularMesh& m = parsed[i].layout.mesh;
    const uint32_t begin = p.vertex_begin[i];
    const int complete = p.complete_levels[i], shown = p.shown_level[i];
    for (uint32_t v = 0; v < m.parents.size(); ++v) {
      const int32_t slot = m.curve[v];
      if (slot < 0) continue;
      const auto& nb = tiles[i].neighbours;
      const auto s = static_cast<size_t>(slot);
      const uint32_t other = s < nb.size() ? nb[s] : kNoTile;
      if (other == kNoTile) continue;  // the input's boundary
      const auto it = batch_index.find(other);
      const int other_level = it != batch_index.end() ? p.complete_levels[it->second]
                              : s < tiles[i].neighbour_levels.size() ? tiles[i].neighbour_levels[s]
                                                                     : -1;
      if (other_level < 0) continue;  // not shown: nothing to match
      const int seam_level = std::min(complete, other_level);
      if (seam_level >= shown) continue;
      if (level_of(m, v) <= seam_level) {
        snaps[static_cast<size_t>(seam_level)].push_back({begin + v, slots});
        p.seams.insert(p.seams.end(), {begin + v, 0, slots++, 0});
      } else {
        p.seams.insert(p.seams.end(), {begin + v, 1, begin + m.parents[v][0], begin + m.parents[v][1]});
      }
    }
    p.seam_begin.push_back(static_cast<uint32_t>(p.seams.size() / 4));
  }
  p.snapshot_begin.push_back(0);
  for (const auto& level : snaps) {
    for (const auto& [v, s] : level) p.snapshots.insert(p.snapshots.end(), {v, s});
    p.snapshot_begin.push_back(static_cast<uint32_t>(p.snapshots.size() / 2));
  }

  clock.lap("seams");
  p.meshes.reserve(n);
  for (ParsedTile& t : parsed) p.meshes.push_back(std::move(t.layout.mesh));
  parsed = {};
  clock.lap("release");
  return p;
}

ShownLevels shown_levels(const ContainerIndex& index, const std::vector<std::pair<uint32_t, int>>& shown) {
  ShownLevels out;
  for (const auto& [tile, level] : shown)
    if (tile < index.tiles.size()) out[tile] = std::clamp(level, 0, index.tiles[tile].levels());
  return out;
}

std::vector<int> neighbour_levels(const ContainerIndex& index, uint32_t tile, const ShownLevels& shown) {
  std::vector<int> out;
  for (uint32_t n : index.tiles[tile].neighbours) {
    const auto it = n == kNoTile ? shown.end() : shown.find(n);
    out.push_back(it == shown.end() ? -1 : it->second);
  }
  return out;
}

std::vector<TileRequest> read_requests(const Container& container, const std::vector<std::pair<uint32_t, int>>& tiles,
                                       const std::vector<std::pair<uint32_t, int>>& shown) {
  const ContainerIndex& index = container.index();
  const ShownLevels levels = shown_levels(index, shown.empty() ? tiles : shown);
  std::vector<TileRequest> out(tiles.size());
  tbb::parallel_for(size_t{0}, tiles.size(), [&](size_t i) {
    const auto [tile, level] = tiles[i];
    out[i].tile = tile;
    out[i].max_level = level;
    out[i].bytes = container.read_levels(tile, level);
    out[i].neighbours = index.tiles[tile].neighbours;
    out[i].neighbour_levels = neighbour_levels(index, tile, levels);
  });
  return out;
}

codec::SemiRegularMesh with_positions(codec::SemiRegularMesh topology, const TileGeometry& geometry) {
  topology.positions.resize(topology.parents.size());
  topology.param.resize(topology.parents.size(), 0.0);
  for (size_t v = 0; v < topology.positions.size(); ++v)
    topology.positions[v] = {geometry.positions[3 * v], geometry.positions[3 * v + 1], geometry.positions[3 * v + 2]};
  return topology;
}

TriangleMesh weld_geometry(const BatchPlan& plan, const std::vector<TileGeometry>& geometry) {
  std::vector<codec::SemiRegularMesh> meshes;
  for (size_t t = 0; t < plan.meshes.size(); ++t) meshes.push_back(with_positions(plan.meshes[t], geometry[t]));
  std::vector<const codec::SemiRegularMesh*> pointers;
  for (const auto& m : meshes) pointers.push_back(&m);
  return codec::weld_meshes(pointers, plan.shown_level);
}

// --- the C++ reference

namespace {

Vec3d at(const Table<double>& x, uint32_t v) { return {x[3 * v], x[3 * v + 1], x[3 * v + 2]}; }
void put(Table<double>& x, uint32_t v, const Vec3d& p) {
  x[3 * v] = p.x;
  x[3 * v + 1] = p.y;
  x[3 * v + 2] = p.z;
}

template <class F>
void for_range(uint32_t begin, uint32_t end, F&& f) {
  if (end > begin) tbb::parallel_for(begin, end, f);
}

// Per vertex, the triangles around it in ascending order (CSR), for the OpenCL normals kernel: one
// work-item per vertex sums its triangles' normals in that order, as decode_batch_cpu's per-tile pass
// adds each triangle's normal to its corners. A tile's triangles use only its own vertices, so each
// tile's part is its own range (3 entries per triangle) and the tiles fill theirs in parallel.
struct TrianglesAround {
  std::vector<uint32_t> begin;  // per vertex + 1
  Table<uint32_t> triangles;
};
TrianglesAround triangles_around(const BatchPlan& p, const Table<uint32_t>& triangles) {
  const uint32_t vertices = p.vertex_count();
  const size_t n = p.tile_ids.size();
  TrianglesAround a;
  a.begin.resize(size_t{vertices} + 1);
  a.begin[vertices] = static_cast<uint32_t>(triangles.size());
  a.triangles.resize(triangles.size());
  tbb::parallel_for(size_t{0}, n, [&](size_t i) {
    const uint32_t v0 = p.vertex_begin[i], v1 = p.vertex_begin[i + 1];
    const size_t t0 = p.triangle_begin[i], t1 = p.triangle_begin[i + 1];
    std::vector<uint32_t> start(v1 - v0 + 1, 0);  // local vertex -> its first entry, from 3 t0
    for (size_t k = 3 * t0; k < 3 * t1; ++k) ++start[triangles[k] - v0 + 1];
    start[0] = static_cast<uint32_t>(3 * t0);
    for (uint32_t v = 0; v < v1 - v0; ++v) start[v + 1] += start[v];
    std::copy(start.begin(), start.end() - 1, a.begin.begin() + v0);
    for (size_t t = t0; t < t1; ++t)
      for (int c = 0; c < 3; ++c) a.triangles[start[triangles[3 * t + static_cast<size_t>(c)] - v0]++] = static_cast<uint32_t>(t);
  });
  return a;
}

// The shown triangles of every tile with batch-wide vertex ids (3 per triangle), for the device.
Table<uint32_t> batch_triangles(const BatchPlan& p) {
  Table<uint32_t> out(3 * size_t{p.triangle_begin.back()});
  tbb::parallel_for(size_t{0}, p.meshes.size(), [&](size_t i) {
    uint32_t* o = out.data() + 3 * size_t{p.triangle_begin[i]};
    for (const Triangle& t : p.meshes[i].faces.back())
      for (size_t c = 0; c < 3; ++c) *o++ = p.vertex_begin[i] + t[c];
  });
  return out;
}

// Every tile's output with its triangles (local indices) and its positions and normals sized (not
// initialised), for the decoders to write into: no batch-wide copy of them is kept.
std::vector<TileGeometry> tile_outputs(const BatchPlan& plan) {
  const size_t n = plan.tile_ids.size();
  std::vector<TileGeometry> out(n);
  tbb::parallel_for(size_t{0}, n, [&](size_t t) {
    TileGeometry& g = out[t];
    g.tile = plan.tile_ids[t];
    g.shown_level = plan.shown_level[t];
    g.complete_levels = plan.complete_levels[t];
    const size_t v0 = plan.vertex_begin[t], v1 = plan.vertex_begin[t + 1];
    g.positions.resize(3 * (v1 - v0));
    g.normals.resize(3 * (v1 - v0));
    const auto& faces = plan.meshes[t].faces.back();  // the tile's own ids
    g.triangles.resize(3 * faces.size());
    if (!faces.empty()) std::memcpy(g.triangles.data(), faces.data(), g.triangles.size() * sizeof(uint32_t));
  });
  return out;
}

}  // namespace

std::vector<TileGeometry> decode_batch_cpu(const BatchPlan& plan) {
  const uint32_t vertices = plan.vertex_count();
  // Every entry of these is written before it is read: x at the base vertices first and at a level's
  // new vertices by its predict step, q by the entropy decoder, world by the details step, snap by the
  // snapshots.
  // world holds a new vertex's detail only where it is not zero (`detailed`); most of the finest levels'
  // are zero, and skipping them in the update and the predict gives the same sums (adding +0 to a sum
  // that started at +0 changes nothing), without writing or reading their 24 bytes.
  Table<double> x(3 * size_t{vertices}), world(3 * size_t{plan.odd_count()}), snap(3 * size_t{plan.snapshot_count()});
  Table<uint8_t> detailed(plan.odd_count());
  Table<codec::QuantizedDetail> q(vertices);
  for_range(0, static_cast<uint32_t>(plan.base_vertex.size()), [&](uint32_t b) {
    for (uint32_t c = 0; c < 3; ++c) x[3 * size_t{plan.base_vertex[b]} + c] = plan.base_xyz[3 * size_t{b} + c];
  });
  auto snapshot = [&](int m) {
    for_range(plan.snapshot_begin[static_cast<size_t>(m)], plan.snapshot_begin[static_cast<size_t>(m) + 1], [&](uint32_t s) {
      const uint32_t v = plan.snapshots[2 * s], slot = plan.snapshots[2 * s + 1];
      for (uint32_t c = 0; c < 3; ++c) snap[3 * slot + c] = x[3 * v + c];
    });
  };
  snapshot(0);
  for (int k = 1; k <= plan.levels; ++k) {
    const size_t kk = static_cast<size_t>(k - 1);
    for_range(plan.chunk_begin[kk], plan.chunk_begin[kk + 1], [&](uint32_t c) {
      const uint32_t* chunk = plan.chunks.data() + 4 * size_t{c};
      const uint32_t first = chunk[2], count = chunk[3] & 0xffff, mask = (chunk[3] >> 16) & 0xff;
      const bool complete = (chunk[3] >> 24) & 1;
      codec::ComponentMask m;
      m.interior = static_cast<uint8_t>(mask & 7);
      m.curve = static_cast<uint8_t>((mask >> 3) & 7);
      m.lattice = ((mask >> 6) & 1) != 0;
      if (m.codes_nothing()) {  // a dropped level: no contexts to build
        std::fill(q.begin() + first, q.begin() + first + count, codec::QuantizedDetail{0, 0, 0});
        return;
      }
      std::vector<codec::CoefficientContext> ctx(count);
      const codec::QuantizedDetail zero{0, 0, 0};
      for (uint32_t i = 0; i < count; ++i) {
        const uint32_t v = first + i;
        const int32_t a = plan.context_parents[2 * v], b = plan.context_parents[2 * v + 1];
        ctx[i] = codec::coefficient_context(a >= 0 ? q[static_cast<uint32_t>(a)] : zero, b >= 0 ? q[static_cast<uint32_t>(b)] : zero, plan.curve[v] != 0);
      }
      codec::decode_chunk(std::span<const uint8_t>(plan.bytes.data() + chunk[0], chunk[1]), complete, ctx, m,
                          std::span<codec::QuantizedDetail>(q.data() + first, count),
                          std::span<const codec::EarlierNeighbours>(plan.context_earlier.data() + first, count));
    });
    const uint32_t odd0 = plan.odd_begin[kk], odd1 = plan.odd_begin[kk + 1];
    for_range(odd0, odd1, [&](uint32_t i) {
      const int32_t* o = plan.odd.data() + BatchPlan::kOddFields * size_t{i};
      const auto v = static_cast<uint32_t>(o[0]);
      const auto detail =
          codec::dequantize_detail(q[v], plan.step_sets.data() + 3 * size_t(o[9]), plan.quantizer == codec::Quantizer::lattice && o[5] == 0);
      if (detail[0] == 0 && detail[1] == 0 && detail[2] == 0) {  // no frame for a zero detail (as codec's inverse)
        detailed[i] = 0;
        return;
      }
      const Vec3d a = at(x, static_cast<uint32_t>(o[1])), b = at(x, static_cast<uint32_t>(o[2]));
      Vec3d c{}, d{};
      if (o[3] >= 0) c = at(x, static_cast<uint32_t>(o[3]));
      if (o[4] >= 0) d = at(x, static_cast<uint32_t>(o[4]));
      const auto f = codec::detail_frame(o[5] != 0, a, b, o[3] >= 0 ? &c : nullptr, o[4] >= 0 ? &d : nullptr);
      put(world, i, f[0] * detail[0] + f[1] * detail[1] + f[2] * detail[2]);
      detailed[i] = 1;
    });
    for_range(plan.update_begin[kk], plan.update_begin[kk + 1], [&](uint32_t g) {
      const uint32_t* group = plan.update_groups.data() + 3 * size_t{g};
      Vec3d u{};
      const double w = plan.update_weight[g];
      for (uint32_t j = group[1]; j < group[1] + group[2]; ++j)
        if (detailed[plan.update_odd[j]]) u = u + at(world, plan.update_odd[j]) * w;
      put(x, group[0], at(x, group[0]) + u * -1.0);
    });
    for_range(odd0, odd1, [&](uint32_t i) {
      const int32_t* o = plan.odd.data() + BatchPlan::kOddFields * size_t{i};
      const uint32_t* t = plan.term_vertex.data() + o[6];
      const double* w = plan.weights.data() + o[8];
      const auto count = static_cast<uint32_t>(o[7]);
      Vec3d p{};
      uint32_t j = 0;
      for (; j + 1 < count; j += 2) p += at(x, t[j]) * w[j] + at(x, t[j + 1]) * w[j + 1];
      if (j < count) p += at(x, t[j]) * w[j];
      put(x, static_cast<uint32_t>(o[0]), p + (detailed[i] ? at(world, i) : Vec3d{}));
    });
    snapshot(k);
  }
  // Per tile (a tile's seams and triangles use only its own vertices): float positions, the seam
  // fixes in vertex order, then the normals; straight into the tile's output.
  std::vector<TileGeometry> out = tile_outputs(plan);
  tbb::parallel_for(size_t{0}, out.size(), [&](size_t t) {
    const uint32_t v0 = plan.vertex_begin[t], v1 = plan.vertex_begin[t + 1];
    float* positions = out[t].positions.data();
    for_range(0, v1 - v0, [&](uint32_t v) {
      for (uint32_t c = 0; c < 3; ++c) positions[3 * v + c] = static_cast<float>(x[3 * size_t{v0 + v} + c]);
    });
    for (uint32_t s = plan.seam_begin[t]; s < plan.seam_begin[t + 1]; ++s) {
      const uint32_t* e = plan.seams.data() + 4 * size_t{s};
      const uint32_t v = e[0] - v0;
      for (uint32_t c = 0; c < 3; ++c)
        positions[3 * v + c] = e[1] == 0 ? static_cast<float>(snap[3 * e[2] + c])
                                         : static_cast<float>((double(positions[3 * (e[2] - v0) + c]) + double(positions[3 * (e[3] - v0) + c])) * 0.5);
    }
    // Normals: each triangle's (unnormalised) normal added to its three corners, triangles in order,
    // so that every vertex sums its triangles in ascending order, as the OpenCL kernel does.
    float* normals = out[t].normals.data();
    std::fill(normals, normals + out[t].normals.size(), 0.0f);  // here, where the sums will find it in the cache
    auto at_local = [&](uint32_t v) { return Vec3f{positions[3 * v], positions[3 * v + 1], positions[3 * v + 2]}; };
    const Table<uint32_t>& tris = out[t].triangles;  // local ids
    for (size_t i = 0; i < tris.size(); i += 3) {
      const Vec3f p0 = at_local(tris[i]), p1 = at_local(tris[i + 1]), p2 = at_local(tris[i + 2]);
      const Vec3f c = cross(p1 - p0, p2 - p0);
      for (size_t k = 0; k < 3; ++k) {
        float* n = normals + 3 * size_t{tris[i + k]};
        const Vec3f sum = Vec3f{n[0], n[1], n[2]} + c;
        n[0] = sum.x, n[1] = sum.y, n[2] = sum.z;
      }
    }
    for_range(0, v1 - v0, [&](uint32_t v) {
      float* n = normals + 3 * size_t{v};
      const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      if (len > 0) n[0] /= len, n[1] /= len, n[2] /= len;
    });
  });
  return out;
}

}  // namespace ooc::kernels

// --- OpenCL

namespace ooc::kernels {

namespace {

// A buffer released on scope exit; never of size zero (OpenCL refuses that).
class DeviceBuffer {
 public:
  DeviceBuffer(const Context& ctx, cl_mem_flags flags, size_t bytes, const void* host = nullptr) {
    cl_int e = CL_SUCCESS;
    static const uint64_t kDummy = 0;
    if (bytes == 0) {
      bytes = sizeof kDummy;
      if (host) host = &kDummy;
    }
    if (host && !(flags & CL_MEM_USE_HOST_PTR)) flags |= CL_MEM_COPY_HOST_PTR;
    if (!host) flags &= ~static_cast<cl_mem_flags>(CL_MEM_USE_HOST_PTR);
    mem_ = clCreateBuffer(ctx.context(), flags, bytes, const_cast<void*>(host), &e);
    check(e, "clCreateBuffer");
  }
  // A read-only table: the device may use the host's memory in place (PoCL's CPU device does), which
  // saves copying the plan. The vector must outlive the buffer.
  template <class T>
  static DeviceBuffer of(const Context& ctx, const T& v) {
    return DeviceBuffer(ctx, CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR, v.size() * sizeof(typename T::value_type), v.empty() ? nullptr : v.data());
  }
  DeviceBuffer() = default;
  DeviceBuffer(DeviceBuffer&& o) noexcept : mem_(o.mem_) { o.mem_ = nullptr; }
  DeviceBuffer& operator=(DeviceBuffer&& o) noexcept {
    std::swap(mem_, o.mem_);
    return *this;
  }
  ~DeviceBuffer() {
    if (mem_) clReleaseMemObject(mem_);
  }
  cl_mem get() const { return mem_; }

 private:
  cl_mem mem_ = nullptr;
};

void set_args(cl_kernel, cl_uint) {}
template <class T, class... Rest>
void set_args(cl_kernel k, cl_uint i, const T& value, const Rest&... rest) {
  if constexpr (std::is_same_v<T, DeviceBuffer>) {
    const cl_mem m = value.get();
    check(clSetKernelArg(k, i, sizeof m, &m), "clSetKernelArg");
  } else {
    check(clSetKernelArg(k, i, sizeof value, &value), "clSetKernelArg");
  }
  set_args(k, i + 1, rest...);
}

}  // namespace

// The decoder's scratch buffers, one per role, kept between batches and regrown with a quarter to spare
// when a batch needs more.
struct OpenClBatchDecoder::Scratch {
  enum Role { x, q, world, detailed, snap, positions, normals, face_normal, roles };
  struct Slot {
    DeviceBuffer buffer;
    size_t bytes = 0;
  };
  Slot slots[roles];

  const DeviceBuffer& get(const Context& ctx, Role role, cl_mem_flags flags, size_t bytes) {
    Slot& s = slots[role];
    if (bytes > s.bytes || s.buffer.get() == nullptr) {
      s.buffer = DeviceBuffer();  // the old one goes first
      s.bytes = std::max<size_t>(bytes + bytes / 4, 64);
      s.buffer = DeviceBuffer(ctx, flags, s.bytes);
    }
    return s.buffer;
  }
};

struct OpenClBatchDecoder::Kernels {
  cl_program program = nullptr;
  cl_kernel scatter_base = nullptr, decode_chunks = nullptr, world_details = nullptr, inverse_update = nullptr, inverse_predict = nullptr,
            take_snapshots = nullptr, to_float = nullptr, fix_seams = nullptr, face_normals = nullptr, vertex_normals = nullptr,
            finish_tiles = nullptr;
  ~Kernels() {
    for (cl_kernel k : {scatter_base, decode_chunks, world_details, inverse_update, inverse_predict, take_snapshots, to_float, fix_seams, face_normals,
                        vertex_normals, finish_tiles})
      if (k) clReleaseKernel(k);
    if (program) clReleaseProgram(program);
  }
};

OpenClBatchDecoder::OpenClBatchDecoder(const Context& context, Normals normals)
    : context_(context), kernels_(std::make_unique<Kernels>()), scratch_(std::make_unique<Scratch>()) {
  cl_device_type type = 0;
  clGetDeviceInfo(context.device(), CL_DEVICE_TYPE, sizeof type, &type, nullptr);
  per_tile_normals_ = normals == Normals::per_tile || (normals == Normals::for_device && (type & CL_DEVICE_TYPE_CPU) != 0);
  cl_device_fp_config fp64 = 0;
  clGetDeviceInfo(context.device(), CL_DEVICE_DOUBLE_FP_CONFIG, sizeof fp64, &fp64, nullptr);
  if (fp64 == 0) fail(ErrorKind::unsupported, "OpenCL device " + context.info().name + " has no double precision, which the decoder needs");
  kernels_->program = context.build("decode.cl", "-cl-std=CL1.2");
  auto make = [&](const char* name) {
    cl_int e = CL_SUCCESS;
    cl_kernel k = clCreateKernel(kernels_->program, name, &e);
    check(e, name);
    return k;
  };
  kernels_->scatter_base = make("scatter_base");
  kernels_->decode_chunks = make("decode_chunks");
  kernels_->world_details = make("world_details");
  kernels_->face_normals = make("face_normals");
  kernels_->inverse_update = make("inverse_update");
  kernels_->inverse_predict = make("inverse_predict");
  kernels_->take_snapshots = make("take_snapshots");
  kernels_->to_float = make("to_float");
  kernels_->fix_seams = make("fix_seams");
  kernels_->vertex_normals = make("vertex_normals");
  kernels_->finish_tiles = make("finish_tiles");
}

OpenClBatchDecoder::~OpenClBatchDecoder() = default;

std::vector<TileGeometry> OpenClBatchDecoder::decode(const BatchPlan& plan) const {
  const Context& ctx = context_;
  const cl_command_queue queue = ctx.queue();
  const uint32_t vertices = plan.vertex_count();
  const auto tiles = static_cast<uint32_t>(plan.tile_ids.size());
  static const bool profile = std::getenv("OOC_KERNEL_PROFILE") != nullptr;
  auto run = [&](cl_kernel k, uint32_t items, size_t local = 64) {
    if (items == 0) return;
    // Work-groups of 64 (the kernels ignore the items past the end): left to itself PoCL's CPU device
    // makes tiny groups, whose overhead dominates these short kernels.
    const size_t global = (items + local - 1) / local * local;
    const auto t0 = std::chrono::steady_clock::now();
    check(clEnqueueNDRangeKernel(queue, k, 1, nullptr, &global, &local, 0, nullptr, nullptr), "clEnqueueNDRangeKernel");
    if (profile) {
      clFinish(queue);
      char name[64] = {};
      clGetKernelInfo(k, CL_KERNEL_FUNCTION_NAME, sizeof name - 1, name, nullptr);
      std::fprintf(stderr, "kernel %s: %u items, %.2f ms\n", name, items, 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
  };
  const DeviceBuffer bytes = DeviceBuffer::of(ctx, plan.bytes), chunks = DeviceBuffer::of(ctx, plan.chunks),
                     parents = DeviceBuffer::of(ctx, plan.context_parents), earlier = DeviceBuffer::of(ctx, plan.context_earlier),
                     curve = DeviceBuffer::of(ctx, plan.curve),
                     odd = DeviceBuffer::of(ctx, plan.odd), step_sets = DeviceBuffer::of(ctx, plan.step_sets),
                     term_vertex = DeviceBuffer::of(ctx, plan.term_vertex), weights = DeviceBuffer::of(ctx, plan.weights),
                     groups = DeviceBuffer::of(ctx, plan.update_groups), update_odd = DeviceBuffer::of(ctx, plan.update_odd),
                     update_weight = DeviceBuffer::of(ctx, plan.update_weight), snapshots = DeviceBuffer::of(ctx, plan.snapshots),
                     seams = DeviceBuffer::of(ctx, plan.seams), seam_begin = DeviceBuffer::of(ctx, plan.seam_begin),
                     base_vertex = DeviceBuffer::of(ctx, plan.base_vertex),
                     base_xyz = DeviceBuffer::of(ctx, plan.base_xyz);
  // x needs no initial value beyond the base vertices (decode_batch_cpu says why).
  Scratch& scratch = *scratch_;
  const DeviceBuffer& x = scratch.get(ctx, Scratch::x, CL_MEM_READ_WRITE, 3 * size_t{vertices} * sizeof(double));
  const auto base_count = static_cast<uint32_t>(plan.base_vertex.size());
  set_args(kernels_->scatter_base, 0, base_vertex, base_xyz, base_count, x);
  run(kernels_->scatter_base, base_count);
  const DeviceBuffer& q = scratch.get(ctx, Scratch::q, CL_MEM_READ_WRITE, 3 * size_t{vertices} * sizeof(int32_t));
  const DeviceBuffer& world = scratch.get(ctx, Scratch::world, CL_MEM_READ_WRITE, 3 * size_t{plan.odd_count()} * sizeof(double));
  const DeviceBuffer& detailed = scratch.get(ctx, Scratch::detailed, CL_MEM_READ_WRITE, size_t{plan.odd_count()});
  const DeviceBuffer& snap = scratch.get(ctx, Scratch::snap, CL_MEM_READ_WRITE, 3 * size_t{plan.snapshot_count()} * sizeof(double));
  const DeviceBuffer& positions = scratch.get(ctx, Scratch::positions, CL_MEM_READ_WRITE, 3 * size_t{vertices} * sizeof(float));
  const DeviceBuffer& normals = scratch.get(ctx, Scratch::normals, CL_MEM_WRITE_ONLY, 3 * size_t{vertices} * sizeof(float));

  auto snapshot = [&](int m) {
    const uint32_t first = plan.snapshot_begin[static_cast<size_t>(m)], count = plan.snapshot_begin[static_cast<size_t>(m) + 1] - first;
    set_args(kernels_->take_snapshots, 0, snapshots, first, count, x, snap);
    run(kernels_->take_snapshots, count);
  };
  snapshot(0);
  const cl_int lattice = plan.quantizer == codec::Quantizer::lattice ? 1 : 0;
  for (int k = 1; k <= plan.levels; ++k) {
    const size_t kk = static_cast<size_t>(k - 1);
    const uint32_t chunk0 = plan.chunk_begin[kk], chunk_count = plan.chunk_begin[kk + 1] - chunk0;
    set_args(kernels_->decode_chunks, 0, bytes, chunks, chunk0, chunk_count, parents, earlier, curve, q);
    run(kernels_->decode_chunks, chunk_count);
    const uint32_t odd0 = plan.odd_begin[kk], odd_count = plan.odd_begin[kk + 1] - odd0;
    set_args(kernels_->world_details, 0, odd, step_sets, odd0, odd_count, x, q, world, detailed, lattice);
    run(kernels_->world_details, odd_count);
    const uint32_t group0 = plan.update_begin[kk], group_count = plan.update_begin[kk + 1] - group0;
    set_args(kernels_->inverse_update, 0, groups, group0, group_count, update_odd, update_weight, world, detailed, x);
    run(kernels_->inverse_update, group_count);
    set_args(kernels_->inverse_predict, 0, odd, odd0, odd_count, term_vertex, weights, world, detailed, x);
    run(kernels_->inverse_predict, odd_count);
    snapshot(k);
  }
  const Table<uint32_t> triangle_table = batch_triangles(plan);
  const DeviceBuffer triangles = DeviceBuffer::of(ctx, triangle_table);
  TrianglesAround around;
  DeviceBuffer vt_begin, vt, triangle_begin, vertex_begin;
  if (per_tile_normals_) {
    triangle_begin = DeviceBuffer::of(ctx, plan.triangle_begin);
    vertex_begin = DeviceBuffer::of(ctx, plan.vertex_begin);
    set_args(kernels_->finish_tiles, 0, x, seams, seam_begin, snap, triangles, triangle_begin, vertex_begin, tiles, positions, normals);
    run(kernels_->finish_tiles, tiles, 1);  // one tile per work-group, so that the tiles spread over the cores
  } else {
    const uint32_t scalars = 3 * vertices;
    set_args(kernels_->to_float, 0, x, scalars, positions);
    run(kernels_->to_float, scalars);
    set_args(kernels_->fix_seams, 0, seams, seam_begin, tiles, snap, positions);
    run(kernels_->fix_seams, tiles);
    around = triangles_around(plan, triangle_table);
    vt_begin = DeviceBuffer::of(ctx, around.begin);
    vt = DeviceBuffer::of(ctx, around.triangles);
    const auto triangle_count = static_cast<uint32_t>(triangle_table.size() / 3);
    const DeviceBuffer& face_normal = scratch.get(ctx, Scratch::face_normal, CL_MEM_READ_WRITE, 3 * size_t{triangle_count} * sizeof(float));
    set_args(kernels_->face_normals, 0, positions, triangles, triangle_count, face_normal);
    run(kernels_->face_normals, triangle_count);
    set_args(kernels_->vertex_normals, 0, face_normal, vt_begin, vt, vertices, normals);
    run(kernels_->vertex_normals, vertices);
  }
  // Each tile's vertices straight into its output (reads queued in order, then one wait).
  std::vector<TileGeometry> out = tile_outputs(plan);
  for (size_t t = 0; t < out.size(); ++t) {
    const size_t offset = 3 * size_t{plan.vertex_begin[t]} * sizeof(float), size = out[t].positions.size() * sizeof(float);
    if (size == 0) continue;
    check(clEnqueueReadBuffer(queue, positions.get(), CL_FALSE, offset, size, out[t].positions.data(), 0, nullptr, nullptr), "clEnqueueReadBuffer");
    check(clEnqueueReadBuffer(queue, normals.get(), CL_FALSE, offset, size, out[t].normals.data(), 0, nullptr, nullptr), "clEnqueueReadBuffer");
  }
  check(clFinish(queue), "clFinish");
  return out;
}

}  // namespace ooc::kernels
