// One bucket of the partition: welding, answering other buckets' vertex requests, and cutting the
// bucket's faces into patches.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numeric>

#include "ooc/error.h"
#include "ooc/vertex_triangles.h"
#include "partition/flat_map.h"
#include "partition/internal.h"

namespace ooc::partition {

WeldKey weld_key(const Vec3f& p, double tolerance) {
  WeldKey key{};
  for (int a = 0; a < 3; ++a) {
    if (tolerance > 0) {
      key.k[a] = static_cast<int64_t>(std::floor(static_cast<double>(p[a]) / tolerance));
    } else {
      const float f = p[a] + 0.0f;  // -0 -> +0
      int32_t bits;
      std::memcpy(&bits, &f, 4);
      key.k[a] = bits;
    }
  }
  return key;
}

Vec3f bucket_point(const Vec3f& p, double tolerance) {
  if (tolerance <= 0) return p;
  Vec3f q;
  for (int a = 0; a < 3; ++a)
    q[a] = static_cast<float>(std::floor(static_cast<double>(p[a]) / tolerance) * tolerance);
  return q;
}

namespace {

// The canonical vertex of every vertex of a bucket: the smallest id among those with its weld key.
// `own` is sorted by id; returns, aligned with it, the index in `own` of each vertex's canonical vertex.
// Vertices are grouped by a 64-bit hash of their key (cheap to sort); equal hashes are then compared
// by key, so a hash collision never welds two different positions.
std::vector<uint32_t> weld(const std::vector<VertexRecord>& own, double tolerance, uint64_t& welded) {
  std::vector<WeldKey> keys(own.size());
  std::vector<std::pair<uint64_t, uint32_t>> order(own.size());
  for (size_t i = 0; i < own.size(); ++i) {
    keys[i] = weld_key(Vec3f{own[i].x, own[i].y, own[i].z}, tolerance);
    uint64_t h = 0x9e3779b97f4a7c15ull;
    for (const int64_t k : keys[i].k) {
      h = (h ^ static_cast<uint64_t>(k)) * 0xff51afd7ed558ccdull;
      h ^= h >> 29;
    }
    order[i] = {h, static_cast<uint32_t>(i)};
  }
  std::sort(order.begin(), order.end());
  std::vector<uint32_t> canonical(own.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i + 1;
    while (j < order.size() && order[j].first == order[i].first) ++j;
    if (j == i + 1) {
      canonical[order[i].second] = order[i].second;
    } else {
      // Same hash: group by key; indices ascend within a group, so the first is the smallest id.
      std::sort(order.begin() + static_cast<std::ptrdiff_t>(i), order.begin() + static_cast<std::ptrdiff_t>(j),
                [&](const auto& x, const auto& y) {
                  return keys[x.second] == keys[y.second] ? x.second < y.second : keys[x.second] < keys[y.second];
                });
      for (size_t g = i; g < j;) {
        size_t h = g;
        while (h < j && keys[order[h].second] == keys[order[g].second]) canonical[order[h++].second] = order[g].second;
        welded += h - g - 1;
        g = h;
      }
    }
    i = j;
  }
  return canonical;
}

std::vector<VertexRecord> load_own_vertices(const Work& work, uint32_t bucket) {
  std::vector<VertexRecord> own = work.vertices->read_as<VertexRecord>(bucket);
  std::sort(own.begin(), own.end(), [](const VertexRecord& a, const VertexRecord& b) { return a.id < b.id; });
  return own;
}

const VertexRecord* find_vertex(const std::vector<VertexRecord>& own, uint32_t id) {
  auto it = std::lower_bound(own.begin(), own.end(), id, [](const VertexRecord& r, uint32_t v) { return r.id < v; });
  return it != own.end() && it->id == id ? &*it : nullptr;
}

class UnionFind {
 public:
  explicit UnionFind(size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0u); }
  uint32_t find(uint32_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  void unite(uint32_t a, uint32_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<uint32_t> parent_;
};

}  // namespace

void serve_requests(Work& work, uint32_t bucket) {
  const std::vector<VertexRecord> own = load_own_vertices(work, bucket);
  uint64_t welded = 0;
  const std::vector<uint32_t> canonical = weld(own, work.options.weld_tolerance, welded);
  std::vector<RequestRecord> req = work.requests->read_as<RequestRecord>(bucket);
  std::sort(req.begin(), req.end(), [](const RequestRecord& a, const RequestRecord& b) {
    return a.bucket != b.bucket ? a.bucket < b.bucket : a.id < b.id;
  });
  req.erase(std::unique(req.begin(), req.end(),
                        [](const RequestRecord& a, const RequestRecord& b) { return a.id == b.id && a.bucket == b.bucket; }),
            req.end());
  std::vector<ForeignRecord> answers;
  std::vector<uint32_t> shared;  // canonical ids of this bucket's vertices that other buckets use
  for (size_t i = 0; i < req.size();) {
    size_t j = i;
    answers.clear();
    while (j < req.size() && req[j].bucket == req[i].bucket) {
      const VertexRecord* v = find_vertex(own, req[j].id);
      if (!v) fail(ErrorKind::corrupt, "partition: vertex " + std::to_string(req[j].id) + " missing from its bucket");
      const VertexRecord& c = own[canonical[static_cast<size_t>(v - own.data())]];
      answers.push_back({v->id, c.id, c.x, c.y, c.z});
      shared.push_back(c.id);
      ++j;
    }
    work.foreign->append_many(req[i].bucket, answers.data(), answers.size());
    i = j;
  }
  std::sort(shared.begin(), shared.end());
  shared.erase(std::unique(shared.begin(), shared.end()), shared.end());
  work.requested->append_many(bucket, shared.data(), shared.size());
}

namespace {

struct HalfEdge {
  uint32_t lo, hi;  // local vertex indices, lo < hi
  uint32_t tri;
  uint32_t forward;  // 1 when the triangle runs lo -> hi
  bool operator<(const HalfEdge& o) const { return lo != o.lo ? lo < o.lo : (hi != o.hi ? hi < o.hi : tri < o.tri); }
};

struct Bucket {
  Bucket(Work& w, uint32_t bucket) : work(w), id(bucket) {}
  Work& work;
  uint32_t id;
  BucketResult result;

  // Local vertices (canonical only).
  std::vector<uint32_t> global;  // local -> canonical global id
  std::vector<Vec3f> position;
  std::vector<uint8_t> shared;   // vertex may be shared with other buckets
  std::vector<Triangle> tris;    // local indices

  void run() {
    load_and_weld();
    if (tris.empty()) {
      result.nodes.emplace_back();
      return;
    }
    drop_duplicates();
    std::vector<uint32_t> leaf_of_tri;
    const uint32_t leaves = split(leaf_of_tri);
    std::vector<HalfEdge> edges = half_edges();
    smooth_leaves(leaf_of_tri, leaves, edges);
    std::vector<uint32_t> patch_of_tri = fix_connectivity(leaf_of_tri, leaves, edges);
    emit(patch_of_tri, edges);
  }

  // Reads the bucket's faces and vertices and numbers the vertices locally. Every input id goes
  // through one hash lookup to its slot (own vertices first, then the foreign ones); a slot's
  // representative (its canonical vertex) owns the local number.
  void load_and_weld() {
    const std::vector<VertexRecord> own = load_own_vertices(work, id);
    const std::vector<uint32_t> canonical = weld(own, work.options.weld_tolerance, result.welded);
    const std::vector<ForeignRecord> foreign = work.foreign->read_as<ForeignRecord>(id);
    std::vector<uint32_t> requested = work.requested->read_as<uint32_t>(id);
    std::sort(requested.begin(), requested.end());
    const auto own_n = static_cast<uint32_t>(own.size());
    FlatMap slot_of(own.size() + foreign.size());
    for (uint32_t i = 0; i < own_n; ++i) slot_of.insert(own[i].id, i);
    // Foreign records with the same canonical vertex share one representative.
    std::vector<uint32_t> rep(own.size() + foreign.size());
    for (uint32_t i = 0; i < own_n; ++i) rep[i] = canonical[i];
    {
      FlatMap first_with(foreign.size());
      for (uint32_t j = 0; j < foreign.size(); ++j) {
        slot_of.insert(foreign[j].id, own_n + j);
        rep[own_n + j] = first_with.insert(foreign[j].canonical, own_n + j);
      }
    }
    std::vector<uint32_t> local_of(own.size() + foreign.size(), UINT32_MAX);
    global.reserve(own.size() + foreign.size());
    position.reserve(own.size() + foreign.size());
    shared.reserve(own.size() + foreign.size());

    const std::vector<FaceRecord> faces = work.faces->read_as<FaceRecord>(id);
    tris.reserve(faces.size());
    for (const FaceRecord& f : faces) {
      uint32_t local[3];
      for (int k = 0; k < 3; ++k) {
        const uint32_t slot = slot_of.find(f.v[k]);
        if (slot == FlatMap::kEmpty)
          fail(ErrorKind::corrupt, "partition: vertex " + std::to_string(f.v[k]) + " of bucket " + std::to_string(id) + " unresolved");
        const uint32_t r = rep[slot];
        uint32_t& l = local_of[r];
        if (l == UINT32_MAX) {
          l = static_cast<uint32_t>(global.size());
          if (r < own_n) {
            global.push_back(own[r].id);
            position.push_back({own[r].x, own[r].y, own[r].z});
            shared.push_back(std::binary_search(requested.begin(), requested.end(), own[r].id));
          } else {
            const ForeignRecord& fr = foreign[r - own_n];
            global.push_back(fr.canonical);
            position.push_back({fr.x, fr.y, fr.z});
            shared.push_back(1);
          }
        }
        local[k] = l;
      }
      if (local[0] == local[1] || local[1] == local[2] || local[0] == local[2]) {
        ++result.dropped_degenerate_after_weld;
        continue;
      }
      tris.push_back({local[0], local[1], local[2]});
    }
    // Own canonical vertices that no face uses, here or in another bucket, are unreferenced.
    for (uint32_t i = 0; i < own_n; ++i)
      if (canonical[i] == i && local_of[i] == UINT32_MAX && !std::binary_search(requested.begin(), requested.end(), own[i].id))
        ++result.unreferenced;
  }

  // The triangles around every vertex (compressed rows, triangles in increasing order).
  VertexTriangles fans;
  void build_vertex_triangles() { fans = VertexTriangles(tris, global.size()); }

  // Exact duplicates (same three vertices, any order) are dropped; the first one in input order stays.
  // Duplicates share their smallest vertex, so only the triangles around it need a look.
  void drop_duplicates() {
    build_vertex_triangles();
    auto sorted = [&](uint32_t t) {
      std::array<uint32_t, 3> k{tris[t][0], tris[t][1], tris[t][2]};
      std::sort(k.begin(), k.end());
      return k;
    };
    std::vector<uint8_t> drop(tris.size(), 0);
    for (uint32_t t = 0; t < tris.size(); ++t) {
      const auto k = sorted(t);
      for (uint32_t o : fans.around(k[0])) {
        if (o >= t) break;  // rows are in increasing triangle order
        if (!drop[o] && sorted(o) == k) {
          drop[t] = 1;
          break;
        }
      }
    }
    size_t w = 0;
    for (size_t t = 0; t < tris.size(); ++t) {
      if (drop[t]) {
        ++result.dropped_duplicate;
        continue;
      }
      tris[w++] = tris[t];
    }
    const bool changed = w != tris.size();
    tris.resize(w);
    result.kept = tris.size();
    if (changed) build_vertex_triangles();
  }

  // Fine kd-tree on triangle centroids. Leaves get at most 85% of a patch, leaving room to absorb
  // pieces in the connectivity fix-up.
  uint32_t split(std::vector<uint32_t>& leaf_of_tri) {
    std::vector<Vec3f> centroid(tris.size());
    for (size_t t = 0; t < tris.size(); ++t)
      centroid[t] = (position[tris[t][0]] + position[tris[t][1]] + position[tris[t][2]]) * (1.0f / 3.0f);
    std::vector<uint32_t> items(tris.size());
    std::iota(items.begin(), items.end(), 0u);
    leaf_of_tri.assign(tris.size(), 0);
    const uint32_t leaf_target = std::max<uint32_t>(1, static_cast<uint32_t>(0.85 * work.options.patch_faces));
    std::vector<KdNode> kd;
    const uint32_t leaves = split_by_rank(centroid, items, leaf_target, kd, leaf_of_tri);
    // The fine tree as tree nodes (boxes are recomputed from the patches later).
    result.nodes.resize(kd.size());
    leaf_node_.assign(leaves, 0);
    for (size_t n = 0; n < kd.size(); ++n) {
      TreeNode& t = result.nodes[n];
      t.split_axis = kd[n].axis;
      t.split_value = kd[n].split;
      if (kd[n].leaf >= 0) {
        leaf_node_[static_cast<size_t>(kd[n].leaf)] = static_cast<uint32_t>(n);
      } else {
        t.children = {static_cast<uint32_t>(kd[n].left), static_cast<uint32_t>(kd[n].right)};
        result.nodes[static_cast<size_t>(kd[n].left)].parent = static_cast<int32_t>(n);
        result.nodes[static_cast<size_t>(kd[n].right)].parent = static_cast<int32_t>(n);
      }
    }
    return leaves;
  }

  // Every triangle edge as a half-edge, sorted by (lo, hi, triangle): built vertex by vertex from the
  // triangles around each vertex, so that only tiny lists are sorted.
  std::vector<HalfEdge> half_edges() const {
    std::vector<HalfEdge> e;
    e.reserve(3 * tris.size());
    std::vector<HalfEdge> local;
    for (uint32_t v = 0; v + 1 < fans.first.size(); ++v) {
      local.clear();
      for (uint32_t t : fans.around(v)) {
        for (int k = 0; k < 3; ++k) {
          const uint32_t a = tris[t][k], b = tris[t][(k + 1) % 3];
          if (std::min(a, b) == v) local.push_back({v, std::max(a, b), t, a < b ? 1u : 0u});
        }
      }
      std::sort(local.begin(), local.end());
      e.insert(e.end(), local.begin(), local.end());
    }
    return e;
  }

  // Cleans the leaf borders that the centroid planes leave: a triangle whose neighbours across two or
  // three of its edges are in one other leaf moves there (when that leaf has room). A plane that grazes
  // the surface otherwise leaves single triangles stranded on the wrong side. A few synchronous rounds.
  void smooth_leaves(std::vector<uint32_t>& leaf_of_tri, uint32_t leaves, const std::vector<HalfEdge>& edges) const {
    const auto n = static_cast<uint32_t>(tris.size());
    // The (up to three) edge neighbours of every triangle, through edges with exactly two faces.
    std::vector<std::array<uint32_t, 3>> nb(n, {UINT32_MAX, UINT32_MAX, UINT32_MAX});
    std::vector<uint8_t> count(n, 0);
    for (size_t i = 0; i + 1 < edges.size(); ++i) {
      if (edges[i].lo != edges[i + 1].lo || edges[i].hi != edges[i + 1].hi) continue;
      if (i + 2 < edges.size() && edges[i + 2].lo == edges[i].lo && edges[i + 2].hi == edges[i].hi) continue;
      if (i > 0 && edges[i - 1].lo == edges[i].lo && edges[i - 1].hi == edges[i].hi) continue;
      const uint32_t a = edges[i].tri, b = edges[i + 1].tri;
      if (count[a] < 3) nb[a][count[a]++] = b;
      if (count[b] < 3) nb[b][count[b]++] = a;
    }
    std::vector<uint32_t> size(leaves, 0);
    for (uint32_t t = 0; t < n; ++t) ++size[leaf_of_tri[t]];
    const uint32_t cap = work.options.patch_faces;
    std::vector<uint32_t> next;
    for (int round = 0; round < 4; ++round) {
      next = leaf_of_tri;
      bool changed = false;
      for (uint32_t t = 0; t < n; ++t) {
        if (count[t] < 2) continue;
        uint32_t l[3];
        for (int k = 0; k < count[t]; ++k) l[k] = leaf_of_tri[nb[t][k]];
        uint32_t target = UINT32_MAX;
        if (l[0] == l[1] || (count[t] == 3 && l[0] == l[2])) target = l[0];
        else if (count[t] == 3 && l[1] == l[2]) target = l[1];
        if (target == UINT32_MAX || target == leaf_of_tri[t] || size[target] >= cap) continue;
        --size[leaf_of_tri[t]];
        ++size[target];
        next[t] = target;
        changed = true;
      }
      leaf_of_tri.swap(next);
      if (!changed) break;
    }
  }

  // Splits every leaf into its edge-connected pieces; the largest piece is the leaf's patch, the others
  // join the neighbouring patch they share most edges with when it has room, or become patches of their
  // own. Returns the patch (index into result.patches order) of each triangle.
  std::vector<uint32_t> fix_connectivity(const std::vector<uint32_t>& leaf_of_tri, uint32_t leaves,
                                         const std::vector<HalfEdge>& edges) {
    const auto n = static_cast<uint32_t>(tris.size());
    UnionFind uf(n);
    for (size_t i = 0; i < edges.size();) {
      size_t j = i;
      while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
      for (size_t a = i + 1; a < j; ++a)
        if (leaf_of_tri[edges[a].tri] == leaf_of_tri[edges[i].tri]) uf.unite(edges[a].tri, edges[i].tri);
        else
          for (size_t b = i; b < a; ++b)
            if (leaf_of_tri[edges[a].tri] == leaf_of_tri[edges[b].tri]) {
              uf.unite(edges[a].tri, edges[b].tri);
              break;
            }
      i = j;
    }
    // Pieces: root -> piece index, sizes, leaf.
    std::vector<uint32_t> piece_of(n);
    std::vector<uint32_t> piece_size, piece_leaf;
    FlatMap piece_index(n / 4 + 16);
    for (uint32_t t = 0; t < n; ++t) {
      const uint32_t r = uf.find(t);
      const uint32_t p = piece_index.insert(r, static_cast<uint32_t>(piece_size.size()));
      if (p == piece_size.size()) {
        piece_size.push_back(0);
        piece_leaf.push_back(leaf_of_tri[t]);
      }
      piece_of[t] = p;
      ++piece_size[p];
    }
    const auto pieces = static_cast<uint32_t>(piece_size.size());
    // The main piece of each leaf: its largest (ties: the first found).
    std::vector<int64_t> main_of_leaf(leaves, -1);
    for (uint32_t p = 0; p < pieces; ++p) {
      int64_t& m = main_of_leaf[piece_leaf[p]];
      if (m < 0 || piece_size[p] > piece_size[static_cast<size_t>(m)]) m = p;
    }
    // group[p]: the piece whose patch p joins (itself for main pieces).
    std::vector<uint32_t> group(pieces);
    std::iota(group.begin(), group.end(), 0u);
    std::vector<uint64_t> group_size(piece_size.begin(), piece_size.end());
    std::vector<uint8_t> settled(pieces, 0);
    for (uint32_t l = 0; l < leaves; ++l)
      if (main_of_leaf[l] >= 0) settled[static_cast<size_t>(main_of_leaf[l])] = 1;
    // Adjacency between pieces (shared edges), counted once per edge group.
    std::vector<std::pair<uint64_t, uint32_t>> adjacency;  // (piece a << 32 | piece b, shared edges)
    {
      std::vector<uint64_t> pairs;
      for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
        for (size_t a = i; a < j; ++a)
          for (size_t b = i; b < j; ++b) {
            const uint32_t pa = piece_of[edges[a].tri], pb = piece_of[edges[b].tri];
            if (pa != pb) pairs.push_back((uint64_t{pa} << 32) | pb);
          }
        i = j;
      }
      std::sort(pairs.begin(), pairs.end());
      for (size_t i = 0; i < pairs.size();) {
        size_t j = i;
        while (j < pairs.size() && pairs[j] == pairs[i]) ++j;
        adjacency.push_back({pairs[i], static_cast<uint32_t>(j - i)});
        i = j;
      }
    }
    auto find_group = [&](uint32_t p) {
      while (group[p] != p) p = group[p] = group[group[p]];
      return p;
    };
    // Merge unsettled pieces into settled neighbours, largest pieces first, for a few rounds (a piece
    // may only touch other unsettled pieces until those are merged).
    std::vector<uint32_t> order;
    for (uint32_t p = 0; p < pieces; ++p)
      if (!settled[p]) order.push_back(p);
    // Smallest first: a big piece that finds no room still makes a reasonable patch, a sliver does not.
    std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
      return piece_size[a] != piece_size[b] ? piece_size[a] < piece_size[b] : a < b;
    });
    const uint64_t cap = work.options.patch_faces;
    // The settled neighbour group with room that shares most edges with piece p (UINT32_MAX: none).
    auto best_group = [&](uint32_t p) {
      auto first = std::lower_bound(adjacency.begin(), adjacency.end(), std::make_pair(uint64_t{p} << 32, 0u));
      uint32_t best = UINT32_MAX, best_shared = 0;
      for (auto it = first; it != adjacency.end() && (it->first >> 32) == p; ++it) {
        const auto q = static_cast<uint32_t>(it->first);
        if (!settled[q]) continue;
        const uint32_t g = find_group(q);
        if (group_size[g] + piece_size[p] > cap) continue;
        if (it->second > best_shared || (it->second == best_shared && g < best)) {
          best = g;
          best_shared = it->second;
        }
      }
      return best;
    };
    auto join = [&](uint32_t p, uint32_t g) {
      group[p] = g;
      group_size[g] += piece_size[p];
      settled[p] = 1;
    };
    // Rounds of merging into settled neighbours (a piece may touch only other unsettled pieces until
    // those are merged).
    for (int round = 0; round < 4; ++round) {
      bool changed = false;
      for (uint32_t p : order) {
        if (settled[p]) continue;
        const uint32_t g = best_group(p);
        if (g != UINT32_MAX) {
          join(p, g);
          changed = true;
        }
      }
      if (!changed) break;
    }
    // The rest: a piece that touches nothing else in the bucket and no other bucket is a
    // whole input component (a loose piece) and joins its leaf's main patch when it has room, or a
    // shared "loose pieces" patch of its leaf; any other piece joins a neighbour settled meanwhile, or
    // becomes a patch of its own (which later pieces may then join).
    std::vector<uint8_t> complete(pieces, 1);
    for (uint32_t t = 0; t < n; ++t)
      for (int k = 0; k < 3; ++k)
        if (shared[tris[t][k]]) complete[piece_of[t]] = 0;
    std::vector<uint8_t> has_neighbour(pieces, 0);
    for (const auto& [key, count] : adjacency) has_neighbour[key >> 32] = 1;
    std::vector<int64_t> loose_of_leaf(leaves, -1);
    for (uint32_t p : order) {
      if (settled[p]) continue;
      if (complete[p] && !has_neighbour[p]) {
        const uint32_t leaf = piece_leaf[p];
        if (main_of_leaf[leaf] >= 0) {
          const uint32_t g = find_group(static_cast<uint32_t>(main_of_leaf[leaf]));
          if (group_size[g] + piece_size[p] <= cap) {
            join(p, g);
            continue;
          }
        }
        if (loose_of_leaf[leaf] >= 0 && group_size[static_cast<size_t>(loose_of_leaf[leaf])] + piece_size[p] <= cap) {
          join(p, static_cast<uint32_t>(loose_of_leaf[leaf]));
          continue;
        }
        loose_of_leaf[leaf] = p;
        settled[p] = 1;
        continue;
      }
      const uint32_t g = best_group(p);
      if (g != UINT32_MAX) join(p, g);
      else settled[p] = 1;
    }
    // Number the patches: one per group root, in order of leaf then first triangle (deterministic).
    std::vector<uint32_t> patch_of_group(pieces, UINT32_MAX);
    std::vector<uint32_t> patch_of_tri(n);
    std::vector<uint32_t> root_order;
    for (uint32_t p = 0; p < pieces; ++p)
      if (find_group(p) == p) root_order.push_back(p);
    std::vector<uint32_t> first_tri(pieces, UINT32_MAX);
    for (uint32_t t = 0; t < n; ++t) {
      const uint32_t g = find_group(piece_of[t]);
      first_tri[g] = std::min(first_tri[g], t);
    }
    std::sort(root_order.begin(), root_order.end(), [&](uint32_t a, uint32_t b) {
      return piece_leaf[a] != piece_leaf[b] ? piece_leaf[a] < piece_leaf[b] : first_tri[a] < first_tri[b];
    });
    result.patches.resize(root_order.size());
    for (uint32_t i = 0; i < root_order.size(); ++i) {
      patch_of_group[root_order[i]] = i;
      result.patches[i].id = i;
      result.patches[i].tree_node = leaf_node_[piece_leaf[root_order[i]]];
      result.nodes[result.patches[i].tree_node].patches.push_back(i);
    }
    for (uint32_t t = 0; t < n; ++t) patch_of_tri[t] = patch_of_group[find_group(piece_of[t])];
    // Edge-connected components of each patch, measured (not assumed).
    UnionFind cc(n);
    for (size_t i = 0; i < edges.size();) {
      size_t j = i;
      while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
      for (size_t a = i + 1; a < j; ++a)
        for (size_t b = i; b < a; ++b)
          if (patch_of_tri[edges[a].tri] == patch_of_tri[edges[b].tri]) cc.unite(edges[a].tri, edges[b].tri);
      i = j;
    }
    for (uint32_t t = 0; t < n; ++t)
      if (cc.find(t) == t) ++result.patches[patch_of_tri[t]].components;
    return patch_of_tri;
  }

  // Writes the patches, their boundary edges and the patches of shared vertices.
  void emit(const std::vector<uint32_t>& patch_of_tri, const std::vector<HalfEdge>& edges) {
    const auto patches = static_cast<uint32_t>(result.patches.size());
    // Patches of each vertex: (vertex, patch) pairs, unique, in vertex order.
    std::vector<uint64_t> vp;
    vp.reserve(global.size() + global.size() / 4);
    std::vector<uint32_t> around;
    for (uint32_t v = 0; v + 1 < fans.first.size(); ++v) {
      around.clear();
      for (uint32_t t : fans.around(v)) around.push_back(patch_of_tri[t]);
      std::sort(around.begin(), around.end());
      around.erase(std::unique(around.begin(), around.end()), around.end());
      for (uint32_t p : around) vp.push_back((uint64_t{v} << 32) | p);
    }
    // A vertex is shared when it has several patches here or is used by another bucket.
    std::vector<uint8_t> multi(global.size(), 0);
    for (size_t i = 0; i < vp.size();) {
      size_t j = i;
      while (j < vp.size() && (vp[j] >> 32) == (vp[i] >> 32)) ++j;
      const auto v = static_cast<uint32_t>(vp[i] >> 32);
      multi[v] = (j - i > 1) || shared[v];
      i = j;
    }
    const uint32_t hs = work.hash_streams;
    std::vector<std::vector<IncidenceRecord>> incid(hs);
    for (const uint64_t x : vp) {
      const auto v = static_cast<uint32_t>(x >> 32);
      if (!multi[v]) continue;
      const uint32_t g = global[v];
      incid[hash_stream(g, hs)].push_back({g, 0, make_ref(id, static_cast<uint32_t>(x))});
    }
    for (uint32_t s = 0; s < hs; ++s) work.incidences->append_many(s, incid[s].data(), incid[s].size());
    incid.clear();

    // Edges: per (edge, patch) the faces and the forward ones.
    std::vector<std::vector<EdgeRecord>> out(hs);
    for (size_t i = 0; i < edges.size();) {
      size_t j = i;
      while (j < edges.size() && edges[j].lo == edges[i].lo && edges[j].hi == edges[i].hi) ++j;
      const uint32_t lo = edges[i].lo, hi = edges[i].hi;
      const bool both_shared = multi[lo] && multi[hi];
      // Group this edge's half-edges by patch (few: usually 1 or 2).
      for (size_t a = i; a < j; ++a) {
        const uint32_t p = patch_of_tri[edges[a].tri];
        bool seen = false;
        for (size_t b = i; b < a; ++b) seen |= patch_of_tri[edges[b].tri] == p;
        if (seen) continue;
        uint32_t faces = 0, forward = 0;
        for (size_t b = a; b < j; ++b)
          if (patch_of_tri[edges[b].tri] == p) {
            ++faces;
            forward += edges[b].forward;
          }
        if (faces == 1) {
          ++result.patches[p].boundary_edges;
          ++result.patch_boundary_edges;
        }
        if (faces != 1 && !both_shared) {
          if (faces >= 3 && a == i && j - i == faces) ++result.non_manifold_edges;  // all on one patch
          continue;
        }
        uint32_t u = global[lo], v = global[hi];
        uint32_t fwd = forward;
        if (u > v) {  // canonical direction is by global id
          std::swap(u, v);
          fwd = faces - forward;
        }
        out[hash_stream((uint64_t{u} << 32) | v, hs)].push_back({u, v, make_ref(id, p), faces, fwd});
      }
      i = j;
    }
    for (uint32_t s = 0; s < hs; ++s) work.edges->append_many(s, out[s].data(), out[s].size());
    out.clear();

    // Patch contents.
    std::vector<std::vector<uint32_t>> tris_of(patches);
    for (uint32_t t = 0; t < tris.size(); ++t) tris_of[patch_of_tri[t]].push_back(t);
    std::vector<uint32_t> local_of(global.size(), UINT32_MAX);
    result.blobs.resize(patches);
    std::vector<uint8_t> blob;
    for (uint32_t p = 0; p < patches; ++p) {
      std::vector<uint32_t> verts;
      for (uint32_t t : tris_of[p])
        for (int k = 0; k < 3; ++k) {
          const uint32_t v = tris[t][k];
          if (local_of[v] == UINT32_MAX) {
            local_of[v] = static_cast<uint32_t>(verts.size());
            verts.push_back(v);
          }
        }
      PatchInfo& info = result.patches[p];
      info.faces = static_cast<uint32_t>(tris_of[p].size());
      info.vertices = static_cast<uint32_t>(verts.size());
      const uint32_t header[2] = {info.vertices, info.faces};
      blob.resize(8 + verts.size() * 16 + tris_of[p].size() * 12);
      uint8_t* w = blob.data();
      std::memcpy(w, header, 8);
      w += 8;
      for (uint32_t v : verts) {
        std::memcpy(w, &global[v], 4);
        w += 4;
      }
      for (uint32_t v : verts) {
        std::memcpy(w, &position[v], 12);
        w += 12;
        info.box.add(position[v]);
      }
      for (uint32_t t : tris_of[p]) {
        info.area += 0.5 * length(cross(Vec3d(position[tris[t][1]]) - Vec3d(position[tris[t][0]]),
                                        Vec3d(position[tris[t][2]]) - Vec3d(position[tris[t][0]])));
        const uint32_t l[3] = {local_of[tris[t][0]], local_of[tris[t][1]], local_of[tris[t][2]]};
        std::memcpy(w, l, 12);
        w += 12;
      }
      for (uint32_t v : verts) local_of[v] = UINT32_MAX;
      result.blobs[p] = work.patches->append(blob.data(), blob.size());
    }
  }

  std::vector<uint32_t> leaf_node_;
};

}  // namespace

BucketResult build_bucket(Work& work, uint32_t bucket) {
  Bucket b(work, bucket);
  b.run();
  return std::move(b.result);
}

}  // namespace ooc::partition
