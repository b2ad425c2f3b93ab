// Mesh statistics by corner records: every triangle (a, b, c) gives the corners (a: b, c), (b: c, a)
// and (c: a, b). Grouped by their vertex, the corners of v list the triangles around v, which is all
// that edge multiplicities, orientation, fans and valences need.
#include "ooc/mesh_stats.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <numeric>
#include <sstream>
#include <unordered_map>

#include "ooc/error.h"
#include "ooc/io.h"
#include "ooc/vertex_triangles.h"

namespace ooc {
namespace {

struct Corner {
  uint32_t v, next, prev;  // the triangle is (v, next, prev) in its winding order
};
static_assert(sizeof(Corner) == 12);

// A triangle that repeats a vertex: counted as degenerate and left out of the edge counts.
bool repeats_a_vertex(uint32_t a, uint32_t b, uint32_t c) { return a == b || b == c || a == c; }

class UnionFind {
 public:
  explicit UnionFind(size_t n = 0) { grow(n); }
  void grow(size_t n) {
    const size_t old = parent_.size();
    if (n <= old) return;
    parent_.resize(n);
    std::iota(parent_.begin() + static_cast<std::ptrdiff_t>(old), parent_.end(), static_cast<uint32_t>(old));
  }
  uint32_t find(uint32_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void unite(uint32_t a, uint32_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }
  size_t size() const { return parent_.size(); }

 private:
  std::vector<uint32_t> parent_;
};

// What the vertices of a chunk add to the statistics, from the triangles around each.
struct Counts {
  // `recording`: how many boundary edges the chunks have kept between them; none is kept past
  // kMaxBoundaryEdges (the loops are not counted then).
  static constexpr uint64_t kMaxBoundaryEdges = uint64_t{32} << 20;
  Counts(uint32_t max_valence, std::atomic<uint64_t>* recording) : valence_histogram(max_valence + 1, 0), recording_(recording) {}
  uint64_t zero_area_triangles = 0, duplicate_triangles = 0, edges = 0, boundary_edges = 0, non_manifold_edges = 0,
           misoriented_edges = 0, non_manifold_vertices = 0;
  std::vector<uint64_t> valence_histogram;
  std::vector<std::pair<uint32_t, uint32_t>> boundary;  // (v, x), v < x

  // Everything about one vertex v from the triangles around it.
  void vertex(const Corner* cs, size_t n, const std::vector<Vec3f>& positions) {
    const uint32_t v = cs[0].v;
    // (neighbour, triangle k, direction): direction 0 when the triangle runs v -> x, 1 when x -> v.
    scratch_.clear();
    for (size_t k = 0; k < n; ++k) {
      scratch_.push_back({cs[k].next, static_cast<uint32_t>(k), 0});
      scratch_.push_back({cs[k].prev, static_cast<uint32_t>(k), 1});
      // Duplicate triangles: counted once, at the triangle's smallest vertex.
      if (v < cs[k].next && v < cs[k].prev) {
        dups_.push_back({std::min(cs[k].next, cs[k].prev), std::max(cs[k].next, cs[k].prev)});
      }
      if (!positions.empty()) {
        const Vec3d p0(positions[v]), p1(positions[cs[k].next]), p2(positions[cs[k].prev]);
        if (v < cs[k].next && v < cs[k].prev && squared_length(cross(p1 - p0, p2 - p0)) == 0.0) ++zero_area_triangles;
      }
    }
    std::sort(dups_.begin(), dups_.end());
    for (size_t i = 1; i < dups_.size(); ++i)
      if (dups_[i] == dups_[i - 1]) ++duplicate_triangles;
    dups_.clear();

    std::sort(scratch_.begin(), scratch_.end(), [](const Ref& x, const Ref& y) { return x.x < y.x; });
    fan_.assign(n, 0);
    std::iota(fan_.begin(), fan_.end(), 0u);
    auto fan_find = [&](uint32_t x) {
      while (fan_[x] != x) x = fan_[x] = fan_[fan_[x]];
      return x;
    };
    uint32_t valence = 0;
    for (size_t i = 0; i < scratch_.size();) {
      size_t j = i;
      uint32_t out = 0;
      while (j < scratch_.size() && scratch_[j].x == scratch_[i].x) {
        out += scratch_[j].dir == 0;
        if (j > i) {
          const uint32_t a = fan_find(scratch_[i].tri), b = fan_find(scratch_[j].tri);
          if (a != b) fan_[std::max(a, b)] = std::min(a, b);
        }
        ++j;
      }
      const uint32_t x = scratch_[i].x;
      const size_t m = j - i;
      ++valence;
      if (v < x) {
        ++edges;
        if (m == 1) {
          ++boundary_edges;
          if (recording_->fetch_add(1, std::memory_order_relaxed) < kMaxBoundaryEdges) boundary.push_back({v, x});
        } else if (m >= 3) {
          ++non_manifold_edges;
        } else if (out != 1) {
          ++misoriented_edges;
        }
      }
      i = j;
    }
    uint32_t fans = 0;
    for (uint32_t k = 0; k < n; ++k) fans += fan_find(k) == k;
    if (fans > 1) ++non_manifold_vertices;
    ++valence_histogram[std::min(valence, (static_cast<uint32_t>(valence_histogram.size()) - 1))];
  }

 private:
  struct Ref {
    uint32_t x, tri, dir;
  };
  std::atomic<uint64_t>* recording_;
  std::vector<Ref> scratch_;
  std::vector<uint32_t> fan_;
  std::vector<std::pair<uint32_t, uint32_t>> dups_;
};

// Collects corners, in memory or in bucket files.
class CornerStore {
 public:
  CornerStore(uint64_t expected_corners, const MeshStatsOptions& options) {
    const uint64_t budget = std::max<uint64_t>(options.memory_bytes / 2, 64u << 20);
    const uint64_t bytes = expected_corners * sizeof(Corner);
    buckets_ = static_cast<uint32_t>(std::min<uint64_t>(4096, (bytes + budget - 1) / budget));
    if (buckets_ <= 1) {
      buckets_ = 1;
      return;
    }
    std::string parent = options.temp_dir;
    if (parent.empty()) {
      const char* t = std::getenv("TMPDIR");
      parent = t && *t ? t : "/tmp";
    }
    dir_ = std::make_unique<TempDir>(parent, "ooc-info");
    for (uint32_t b = 0; b < buckets_; ++b)
      files_.push_back(std::make_unique<AtomicOutputFile>(dir_->file("bucket-" + std::to_string(b)), 256 << 10));
  }

  void add(const Corner& c) {
    if (buckets_ == 1) {
      memory_.push_back(c);
      return;
    }
    files_[c.v % buckets_]->write(&c, sizeof c);
  }

  uint32_t buckets() const { return buckets_; }

  // The corners of bucket b, grouped by vertex in ascending order (a counting sort: bucket b holds
  // the vertices v with v % buckets == b, so v / buckets numbers them densely).
  std::vector<Corner> take(uint32_t b) {
    std::vector<Corner> in;
    if (buckets_ == 1) {
      in.swap(memory_);
    } else {
      files_[b]->commit();
      const auto bytes = read_file(files_[b]->final_path(), UINT64_MAX);
      in.resize(bytes.size() / sizeof(Corner));
      std::memcpy(in.data(), bytes.data(), in.size() * sizeof(Corner));
      std::remove(files_[b]->final_path().c_str());
    }
    if (in.empty()) return in;
    std::vector<uint32_t> key(in.size());
    uint32_t top = 0;
    for (size_t i = 0; i < in.size(); ++i) top = std::max(top, key[i] = in[i].v / buckets_);
    std::vector<uint64_t> start(size_t{top} + 2, 0);
    for (uint32_t k : key) ++start[size_t{k} + 1];
    for (size_t k = 1; k < start.size(); ++k) start[k] += start[k - 1];
    std::vector<Corner> out(in.size());
    for (size_t i = 0; i < in.size(); ++i) out[start[key[i]]++] = in[i];
    return out;
  }

 private:
  uint32_t buckets_ = 1;
  std::vector<Corner> memory_;
  std::unique_ptr<TempDir> dir_;
  std::vector<std::unique_ptr<AtomicOutputFile>> files_;
};

class StatsBuilder final : public MeshSink {
 public:
  // `collect_corners` false: finish() gets the triangles and finds each vertex's corners through a
  // vertex-to-triangle table instead of storing them (the mesh is in memory already).
  StatsBuilder(MeshStatistics& stats, const MeshStatsOptions& options, uint64_t expected_triangles, bool keep_positions,
               bool collect_corners = true)
      : stats_(stats),
        options_(options),
        corners_(collect_corners ? 3 * expected_triangles : 0, options),
        keep_positions_(keep_positions),
        collect_corners_(collect_corners) {}

  void on_header(const MeshHeader& h) override { stats_.header = h; }

  void on_vertices(uint64_t first, std::span<const float> xyz) override {
    const size_t n = xyz.size() / 3;
    for (size_t i = 0; i < n; ++i) stats_.box.add(Vec3f{xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]});
    stats_.vertices = std::max<uint64_t>(stats_.vertices, first + n);
    if (keep_positions_) {
      if (positions_.size() < first + n) positions_.resize(first + n);
      std::memcpy(&positions_[first], xyz.data(), xyz.size_bytes());
    }
  }

  void on_triangles(std::span<const uint32_t> idx) override {
    for (size_t t = 0; t + 2 < idx.size(); t += 3) {
      const uint32_t a = idx[t], b = idx[t + 1], c = idx[t + 2];
      ++stats_.triangles;
      const uint32_t top = std::max({a, b, c});
      if (top >= referenced_.size()) {
        referenced_.resize(std::max<size_t>(top + 1, referenced_.size() * 3 / 2), false);
        uf_.grow(referenced_.size());
      }
      referenced_[a] = referenced_[b] = referenced_[c] = true;
      uf_.unite(a, b);
      uf_.unite(b, c);
      if (repeats_a_vertex(a, b, c)) {
        ++stats_.degenerate_triangles;
        continue;
      }
      if (!collect_corners_) continue;
      corners_.add({a, b, c});
      corners_.add({b, c, a});
      corners_.add({c, a, b});
    }
  }

  // `triangles`: the mesh's, when the builder does not collect corners.
  void finish(const std::vector<Vec3f>* positions_in, std::span<const Triangle> triangles = {}) {
    const std::vector<Vec3f>& positions = positions_in ? *positions_in : positions_;
    stats_.valence_histogram.assign(options_.max_valence + 1, 0);
    if (collect_corners_) {
      for (uint32_t b = 0; b < corners_.buckets(); ++b) {
        throw_if_interrupted();
        const std::vector<Corner> cs = corners_.take(b);
        // Chunks of whole vertices, counted in parallel and added up in chunk order.
        std::vector<size_t> chunk_begin{0};
        for (size_t i = 0; i < cs.size();) {
          size_t j = std::min(cs.size(), i + kChunkCorners);
          while (j < cs.size() && cs[j].v == cs[j - 1].v) ++j;
          chunk_begin.push_back(j);
          i = j;
        }
        count_chunks(chunk_begin.size() - 1, [&](size_t c, Counts& out) {
          count_vertices(cs.data() + chunk_begin[c], chunk_begin[c + 1] - chunk_begin[c], positions, out);
        });
      }
    } else {
      // The same corners in the same order (by vertex, then by triangle), each chunk of whole vertices
      // made from the table where it is counted.
      throw_if_interrupted();
      const VertexTriangles fans(triangles, referenced_.size());
      std::vector<size_t> chunk_begin{0};
      for (size_t v = 0; v < referenced_.size();) {
        size_t w = v + 1;
        while (w < referenced_.size() && fans.first[w] - fans.first[v] < kChunkCorners) ++w;
        chunk_begin.push_back(w);
        v = w;
      }
      count_chunks(chunk_begin.size() - 1, [&](size_t c, Counts& out) {
        std::vector<Corner> cs;
        cs.reserve(fans.first[chunk_begin[c + 1]] - fans.first[chunk_begin[c]]);
        for (auto v = static_cast<uint32_t>(chunk_begin[c]); v < chunk_begin[c + 1]; ++v)
          for (uint32_t t : fans.around(v)) {
            const Triangle& tri = triangles[t];
            if (repeats_a_vertex(tri[0], tri[1], tri[2])) continue;
            const int k = tri[0] == v ? 0 : tri[1] == v ? 1 : 2;
            cs.push_back({v, tri[(k + 1) % 3], tri[(k + 2) % 3]});
          }
        count_vertices(cs.data(), cs.size(), positions, out);
      });
    }
    // Components and unreferenced vertices.
    for (uint64_t v = 0; v < stats_.vertices; ++v) {
      if (v >= referenced_.size() || !referenced_[v]) {
        ++stats_.unreferenced_vertices;
        continue;
      }
      if (uf_.find(static_cast<uint32_t>(v)) == v) ++stats_.components;
    }
    count_boundary_loops();
    if (!positions.empty()) count_duplicate_positions(positions);
  }

 private:
  // `count(c, out)` for chunks 0 .. n - 1 in parallel, then their counts added up in chunk order.
  template <class CountChunk>
  void count_chunks(size_t n, const CountChunk& count) {
    std::vector<Counts> counts(n, Counts(options_.max_valence, &boundary_recorded_));
    tbb::parallel_for(size_t{0}, n, [&](size_t c) { count(c, counts[c]); });
    for (const Counts& c : counts) add(c);
  }

  // Counts each vertex of corners grouped by vertex.
  static void count_vertices(const Corner* cs, size_t n, const std::vector<Vec3f>& positions, Counts& out) {
    for (size_t i = 0; i < n;) {
      size_t j = i;
      while (j < n && cs[j].v == cs[i].v) ++j;
      out.vertex(cs + i, j - i, positions);
      i = j;
    }
  }

  // The counts of a chunk of vertices added to the statistics (the boundary edges in chunk order).
  void add(const Counts& c) {
    stats_.zero_area_triangles += c.zero_area_triangles;
    stats_.duplicate_triangles += c.duplicate_triangles;
    stats_.edges += c.edges;
    stats_.boundary_edges += c.boundary_edges;
    stats_.non_manifold_edges += c.non_manifold_edges;
    stats_.misoriented_edges += c.misoriented_edges;
    stats_.non_manifold_vertices += c.non_manifold_vertices;
    for (size_t k = 0; k < c.valence_histogram.size(); ++k) stats_.valence_histogram[k] += c.valence_histogram[k];
    boundary_.insert(boundary_.end(), c.boundary.begin(), c.boundary.end());
  }

  void count_boundary_loops() {
    if (stats_.boundary_edges > Counts::kMaxBoundaryEdges) return;
    std::unordered_map<uint32_t, uint32_t> id;
    id.reserve(boundary_.size() * 2);
    for (const auto& [a, b] : boundary_) {
      id.emplace(a, static_cast<uint32_t>(id.size()));
      id.emplace(b, static_cast<uint32_t>(id.size()));
    }
    UnionFind uf(id.size());
    for (const auto& [a, b] : boundary_) uf.unite(id[a], id[b]);
    uint64_t loops = 0;
    for (uint32_t i = 0; i < id.size(); ++i) loops += uf.find(i) == i;
    stats_.boundary_loops = loops;
  }

  void count_duplicate_positions(const std::vector<Vec3f>& positions) {
    std::vector<std::array<uint32_t, 3>> keys(positions.size());
    for (size_t i = 0; i < positions.size(); ++i) {
      // +0 and -0 are the same position.
      const float c[3] = {positions[i].x + 0.0f, positions[i].y + 0.0f, positions[i].z + 0.0f};
      std::memcpy(keys[i].data(), c, 12);
    }
    tbb::parallel_sort(keys.begin(), keys.end());  // the same count as any sort: equal keys end up together
    uint64_t d = 0;
    for (size_t i = 1; i < keys.size(); ++i) d += keys[i] == keys[i - 1];
    stats_.duplicate_positions = d;
  }

  static constexpr size_t kChunkCorners = size_t{1} << 16;

  MeshStatistics& stats_;
  const MeshStatsOptions& options_;
  CornerStore corners_;
  bool keep_positions_;
  bool collect_corners_;
  std::vector<Vec3f> positions_;
  std::vector<bool> referenced_;
  UnionFind uf_;
  std::vector<std::pair<uint32_t, uint32_t>> boundary_;
  std::atomic<uint64_t> boundary_recorded_{0};
};

}  // namespace

MeshStatistics compute_mesh_statistics(const std::string& path, const MeshStatsOptions& options) {
  MeshStatistics stats;
  const MeshHeader header = read_mesh_header(path);
  uint64_t expected = header.face_count;
  if (expected == kUnknownCount) {
    FileSource probe(path);
    expected = probe.size() == ByteSource::kUnknownSize ? 0 : probe.size() / 8;
  }
  // Positions are kept (for duplicate and zero-area checks) when they take at most a quarter of the budget.
  const bool keep = header.vertex_count != kUnknownCount ? header.vertex_count * 12 <= options.memory_bytes / 4
                                                         : expected * 6 <= options.memory_bytes / 4;
  StatsBuilder builder(stats, options, expected, keep);
  stats.read = read_mesh(path, builder);
  builder.finish(nullptr);
  return stats;
}

MeshStatistics compute_mesh_statistics(const TriangleMesh& mesh, const MeshStatsOptions& options) {
  MeshStatistics stats;
  StatsBuilder builder(stats, options, mesh.triangles.size(), false, false);
  builder.on_vertices(0, std::span<const float>(reinterpret_cast<const float*>(mesh.positions.data()), 3 * mesh.positions.size()));
  builder.on_triangles(
      std::span<const uint32_t>(reinterpret_cast<const uint32_t*>(mesh.triangles.data()), 3 * mesh.triangles.size()));
  stats.read.vertices = mesh.positions.size();
  stats.read.triangles = mesh.triangles.size();
  builder.finish(&mesh.positions, mesh.triangles);
  return stats;
}

std::string format_mesh_statistics(const MeshStatistics& s) {
  std::ostringstream o;
  auto line = [&](const char* key, const std::string& value) { o << key << ": " << value << "\n"; };
  auto count = [](uint64_t v) { return v == kUnknownCount ? std::string("not counted") : std::to_string(v); };
  line("file", s.header.path);
  line("format", to_string(s.header.format));
  line("vertices", std::to_string(s.vertices));
  line("faces", std::to_string(s.triangles));
  if (s.read.polygons_fanned) line("polygons fan-triangulated", std::to_string(s.read.polygons_fanned));
  if (s.read.short_faces) line("faces with fewer than 3 vertices (dropped)", std::to_string(s.read.short_faces));
  if (s.read.strip_degenerates) line("degenerate strip triangles (dropped)", std::to_string(s.read.strip_degenerates));
  if (!s.box.empty()) {
    std::ostringstream b;
    b.precision(9);
    b << "[" << s.box.lo.x << ", " << s.box.lo.y << ", " << s.box.lo.z << "] - [" << s.box.hi.x << ", " << s.box.hi.y
      << ", " << s.box.hi.z << "]";
    line("bounding box", b.str());
    std::ostringstream d;
    d.precision(9);
    d << s.box.diagonal();
    line("bounding box diagonal", d.str());
  }
  line("edges", std::to_string(s.edges));
  line("boundary edges", std::to_string(s.boundary_edges));
  line("boundary loops", count(s.boundary_loops));
  line("non-manifold edges", std::to_string(s.non_manifold_edges));
  line("non-manifold vertices", std::to_string(s.non_manifold_vertices));
  line("misoriented edges", std::to_string(s.misoriented_edges));
  line("components", std::to_string(s.components));
  line("unreferenced vertices", std::to_string(s.unreferenced_vertices));
  line("degenerate faces (repeated vertex)", std::to_string(s.degenerate_triangles));
  line("zero-area faces", s.duplicate_positions == kUnknownCount ? std::string("not counted") : std::to_string(s.zero_area_triangles));
  line("duplicate faces", std::to_string(s.duplicate_triangles));
  line("duplicate vertex positions", count(s.duplicate_positions));
  line("euler characteristic", std::to_string(s.euler_characteristic()));
  line("closed", s.closed() ? "yes" : "no");
  line("manifold", s.manifold() ? "yes" : "no");
  std::ostringstream v;
  bool first = true;
  for (size_t k = 0; k < s.valence_histogram.size(); ++k) {
    if (s.valence_histogram[k] == 0) continue;
    v << (first ? "" : " ") << k << (k + 1 == s.valence_histogram.size() ? "+" : "") << ":" << s.valence_histogram[k];
    first = false;
  }
  line("valence histogram", v.str());
  return o.str();
}

}  // namespace ooc
