#include "codec/wavelet.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <span>
#include <unordered_map>

#include "codec/subdivision.h"
#include "ooc/vertex_triangles.h"

namespace ooc::codec {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Zorin's weights for the neighbours s_0..s_{K-1} of an extraordinary vertex of valence K (s_0 the
// other end of the edge); the vertex itself weighs 3/4.
std::vector<double> zorin_weights(int k) {
  std::vector<double> w(static_cast<size_t>(k), 0.0);
  if (k == 3) {
    w = {5.0 / 12, -1.0 / 12, -1.0 / 12};
  } else if (k == 4) {
    w = {3.0 / 8, 0.0, -1.0 / 8, 0.0};
  } else {
    for (int j = 0; j < k; ++j)
      w[static_cast<size_t>(j)] = (0.25 + std::cos(2 * kPi * j / k) + 0.5 * std::cos(4 * kPi * j / k)) / k;
  }
  return w;
}

// Neighbours of a vertex in CCW order starting at s0, from its fan: (next, prev) of each CCW triangle
// (v, next, prev), in triangle order. Empty when the fan is not a closed disk. Where several triangles
// run v -> x (non-manifold), the last one is taken, as a map keyed by `next` would keep.
std::vector<uint32_t> ring_of_fan(std::span<const std::pair<uint32_t, uint32_t>> fan, uint32_t s0) {
  const auto size = static_cast<uint32_t>(fan.size());
  auto next_of = [&](uint32_t x) {
    uint32_t found = UINT32_MAX;
    for (const auto& [next, prev] : fan)
      if (next == x) found = prev;
    return found;
  };
  std::vector<uint32_t> out{s0};
  uint32_t cur = s0;
  for (uint32_t i = 0; i < size; ++i) {
    cur = next_of(cur);
    if (cur == UINT32_MAX) return {};
    if (cur == s0) return out.size() == size ? out : std::vector<uint32_t>{};
    out.push_back(cur);
  }
  return {};
}

// The coarse mesh of a level: vertex fans (CSR), from which the opposite vertices of an edge, valences
// and boundary neighbours follow. A fan holds a handful of triangles, so scanning it beats hashing.
struct Coarse {
  // Per vertex (CSR): (next, prev) of each CCW triangle (v, next, prev), in triangle order.
  std::vector<uint32_t> fan_begin;
  std::vector<std::pair<uint32_t, uint32_t>> fan;
  std::vector<uint32_t> valences;       // distinct neighbours
  std::vector<uint8_t> on_boundary;
  std::vector<std::vector<uint32_t>> boundary_nbrs;  // empty inside (no allocation)

  Coarse(const std::vector<Triangle>& tris, uint32_t vertices)
      : fan_begin(vertices + 1, 0), valences(vertices, 0), on_boundary(vertices, 0), boundary_nbrs(vertices) {
    for (const Triangle& t : tris)
      for (int k = 0; k < 3; ++k) ++fan_begin[t[k] + 1];
    for (uint32_t v = 0; v < vertices; ++v) fan_begin[v + 1] += fan_begin[v];
    fan.resize(fan_begin[vertices]);
    std::vector<uint32_t> fill(fan_begin.begin(), fan_begin.end() - 1);
    for (const Triangle& t : tris)
      for (int k = 0; k < 3; ++k) fan[fill[t[k]]++] = {t[(k + 1) % 3], t[(k + 2) % 3]};
    // A boundary edge is used by one triangle: a -> b with no other a -> b and no b -> a. Each is met
    // once, from its only triangle, in vertex then triangle order.
    for (uint32_t a = 0; a < vertices; ++a)
      for (uint32_t i = fan_begin[a]; i < fan_begin[a + 1]; ++i) {
        const uint32_t b = fan[i].first;
        if (runs(a, b) + runs(b, a) != 1) continue;
        boundary_nbrs[a].push_back(b);
        boundary_nbrs[b].push_back(a);
        on_boundary[a] = on_boundary[b] = 1;
      }
    std::vector<uint32_t> n;
    for (uint32_t v = 0; v < vertices; ++v) {
      n.clear();
      for (uint32_t i = fan_begin[v]; i < fan_begin[v + 1]; ++i) {
        n.push_back(fan[i].first);
        n.push_back(fan[i].second);
      }
      std::sort(n.begin(), n.end());
      valences[v] = static_cast<uint32_t>(std::unique(n.begin(), n.end()) - n.begin());
    }
  }
  // Triangles that run a -> b.
  int runs(uint32_t a, uint32_t b) const {
    int count = 0;
    for (uint32_t i = fan_begin[a]; i < fan_begin[a + 1]; ++i) count += fan[i].first == b;
    return count;
  }
  uint32_t valence(uint32_t v) const { return valences[v]; }
  bool boundary(uint32_t v) const { return on_boundary[v] != 0; }
  // The opposite vertex across edge (a, b) of the triangle that runs a -> b (the last such triangle on
  // a non-manifold edge), or UINT32_MAX.
  uint32_t opposite(uint32_t a, uint32_t b) const {
    if (a >= valences.size()) return UINT32_MAX;
    uint32_t found = UINT32_MAX;
    for (uint32_t i = fan_begin[a]; i < fan_begin[a + 1]; ++i)
      if (fan[i].first == b) found = fan[i].second;
    return found;
  }
  // Neighbours of v in CCW order starting at s0 (empty when the fan is not a closed disk).
  std::vector<uint32_t> ring(uint32_t v, uint32_t s0) const {
    return ring_of_fan(std::span(fan.data() + fan_begin[v], fan_begin[v + 1] - fan_begin[v]), s0);
  }
  const std::vector<uint32_t>& boundary_neighbours(uint32_t v) const { return boundary_nbrs[v]; }
  // The butterfly's vertices across the edge of odd vertex `odd` (parents a < b): c, d and, on request,
  // the four wings (the apexes across the outer edges of (a, b, c) and (b, a, d)).
  void across(uint32_t /*odd*/, uint32_t a, uint32_t b, uint32_t& c, uint32_t& d) const {
    c = opposite(a, b);
    d = opposite(b, a);
  }
  void wings(uint32_t a, uint32_t b, uint32_t c, uint32_t d, uint32_t w[4]) const {
    w[0] = opposite(c, b), w[1] = opposite(a, c), w[2] = opposite(d, a), w[3] = opposite(b, d);
  }
};

// A side of a coarse triangle, t << 2 | j: its edge from corner j to corner j + 1.
constexpr uint32_t side_id(size_t t, uint32_t j) { return static_cast<uint32_t>(t) << 2 | j; }

// Whether coarse triangle t (corners c) is split in `fine` as subdivide() splits it: children 4t..4t+3
// are (c0, ab, ca), (ab, c1, bc), (ca, bc, c2), (ab, bc, ca), and each side's vertex (ab, bc, ca) is a
// vertex of the level, [coarse_n, fine_n), whose parents are the side's ends.
bool split_as_subdivide(const SemiRegularMesh& mesh, const std::vector<Triangle>& fine, size_t t, const Triangle& c, uint32_t coarse_n,
                        uint32_t fine_n) {
  const Triangle& mid = fine[4 * t + 3];
  auto is = [](const Triangle& f, uint32_t x, uint32_t y, uint32_t z) { return f[0] == x && f[1] == y && f[2] == z; };
  if (!is(fine[4 * t], c[0], mid[0], mid[2]) || !is(fine[4 * t + 1], mid[0], c[1], mid[1]) || !is(fine[4 * t + 2], mid[2], mid[1], c[2]))
    return false;
  for (size_t j = 0; j < 3; ++j) {
    const uint32_t m = mid[j], x = c[j], y = c[(j + 1) % 3];
    if (m < coarse_n || m >= fine_n || mesh.parents[m][0] != std::min(x, y) || mesh.parents[m][1] != std::max(x, y)) return false;
  }
  return true;
}

// The coarse mesh of a level read off its 1:4 split, in subdivide()'s layout: the children of coarse
// triangle t are fine triangles 4t..4t+3, (c0, ab, ca), (ab, c1, bc), (ca, bc, c2), (ab, bc, ca), where
// ab is the vertex that splits edge (c0, c1). Each coarse edge has one vertex that splits it, so the
// triangles of an edge are those whose middle child names that vertex, a vertex's valence is the
// number of edges split around it and an edge is on the boundary when one triangle has it: no fans,
// no sorting, no hashing. Answers exactly what Coarse answers (tested against it); build() refuses a
// level in another layout, or with an edge of more than two triangles, and Coarse then serves it.
class SplitAdjacency {
 public:
  bool build(const SemiRegularMesh& mesh, const std::vector<Triangle>& coarse, const std::vector<Triangle>& fine, uint32_t coarse_n, uint32_t fine_n) {
    coarse_ = &coarse;
    fine_ = &fine;
    coarse_n_ = coarse_n;
    const size_t faces = coarse.size();
    if (fine.size() != 4 * faces || fine_n < coarse_n || faces >= (size_t{1} << 30)) return false;
    const uint32_t odd = fine_n - coarse_n;
    edge_tri_.assign(2 * size_t{odd}, UINT32_MAX);
    valence_.assign(coarse_n, 0);
    for (size_t t = 0; t < faces; ++t) {
      const Triangle& c = coarse[t];
      const Triangle& mid = fine[4 * t + 3];
      if (c[0] == c[1] || c[1] == c[2] || c[2] == c[0] || c[0] >= coarse_n || c[1] >= coarse_n || c[2] >= coarse_n) return false;
      if (!split_as_subdivide(mesh, fine, t, c, coarse_n, fine_n)) return false;
      for (uint32_t j = 0; j < 3; ++j) {
        uint32_t* slot = &edge_tri_[2 * size_t{mid[j] - coarse_n}];
        const uint32_t side = side_id(t, j);
        if (slot[0] == UINT32_MAX) slot[0] = side;
        else if (slot[1] == UINT32_MAX) slot[1] = side;
        else return false;  // a third triangle on one edge: Coarse's rule for it is the last fan entry
      }
    }
    // Every vertex of the level splits an edge of a triangle (else Coarse would see no edge for it).
    on_boundary_.assign(coarse_n, 0);
    boundary_edges_.clear();
    for (uint32_t i = 0; i < odd; ++i) {
      const uint32_t side = edge_tri_[2 * size_t{i}];
      if (side == UINT32_MAX) return false;
      const uint32_t t = side >> 2;
      const auto& [a, b] = mesh.parents[coarse_n + i];
      ++valence_[a];
      ++valence_[b];
      if (edge_tri_[2 * size_t{i} + 1] != UINT32_MAX) continue;
      on_boundary_[a] = on_boundary_[b] = 1;
      // Coarse lists boundary neighbours from vertex x = the edge's start in its triangle, fans in
      // triangle order: sorted by (x, triangle).
      const bool forward = coarse[t][side & 3] == a;
      boundary_edges_.push_back({forward ? a : b, t, forward ? b : a});
    }
    std::sort(boundary_edges_.begin(), boundary_edges_.end());
    boundary_slot_.clear();
    boundary_lists_.clear();
    for (const auto& [x, t, y] : boundary_edges_) {
      list_of(x).push_back(y);
      list_of(y).push_back(x);
    }
    // Fans (in triangle order) of the vertices whose rings Zorin's stencils read: interior, valence not 6.
    fan_slot_.clear();
    fans_.clear();
    bool any = false;
    for (uint32_t v = 0; v < coarse_n && !any; ++v) any = valence_[v] != 6 && !on_boundary_[v];
    if (any)
      for (size_t t = 0; t < faces; ++t) {
        const Triangle& c = coarse[t];
        for (int k = 0; k < 3; ++k) {
          const uint32_t v = c[static_cast<size_t>(k)];
          if (valence_[v] == 6 || on_boundary_[v]) continue;
          auto [it, fresh] = fan_slot_.emplace(v, static_cast<uint32_t>(fans_.size()));
          if (fresh) fans_.emplace_back();
          fans_[it->second].push_back({c[static_cast<size_t>((k + 1) % 3)], c[static_cast<size_t>((k + 2) % 3)]});
        }
      }
    return true;
  }

  uint32_t valence(uint32_t v) const { return valence_[v]; }
  bool boundary(uint32_t v) const { return on_boundary_[v] != 0; }
  const std::vector<uint32_t>& boundary_neighbours(uint32_t v) const {
    static const std::vector<uint32_t> none;
    auto it = boundary_slot_.find(v);
    return it == boundary_slot_.end() ? none : boundary_lists_[it->second];
  }
  std::vector<uint32_t> ring(uint32_t v, uint32_t s0) const {
    auto it = fan_slot_.find(v);
    if (it == fan_slot_.end()) return {};
    const auto& fan = fans_[it->second];
    return ring_of_fan(std::span(fan.data(), fan.size()), s0);
  }
  void across(uint32_t odd, uint32_t a, uint32_t b, uint32_t& c, uint32_t& d) {
    c = opposite(odd, a, b, &side_c_);
    d = opposite(odd, b, a, &side_d_);
  }
  // After across(): the wings of its edge. The triangle that runs a -> b has the edge as its side j, so
  // its sides j + 1 and j + 2 are (b, c) and (c, a); likewise (a, d) and (d, b) for the one that runs b -> a.
  void wings(uint32_t a, uint32_t b, uint32_t c, uint32_t d, uint32_t w[4]) const {
    w[0] = opposite(split(side_c_, 1), c, b), w[1] = opposite(split(side_c_, 2), a, c);
    w[2] = opposite(split(side_d_, 1), d, a), w[3] = opposite(split(side_d_, 2), b, d);
  }

 private:
  // The vertex that splits side (j + turn) mod 3 of coarse triangle t, for `side` = t << 2 | j.
  uint32_t split(uint32_t side, uint32_t turn) const {
    return (*fine_)[4 * size_t{side >> 2} + 3][((side & 3) + turn) % 3];
  }
  // The third vertex of the last triangle (in triangle order) of the edge split by `odd`, (x, y), that
  // runs x -> y (as Coarse::opposite); that triangle's side in *side_out. A triangle holds the edge as
  // its side j, from corner j to corner j + 1, so it runs x -> y when corner j is x.
  uint32_t opposite(uint32_t odd, uint32_t x, [[maybe_unused]] uint32_t y, uint32_t* side_out = nullptr) const {
    uint32_t found = UINT32_MAX;
    const uint32_t* slot = &edge_tri_[2 * size_t{odd - coarse_n_}];
    for (int i = 0; i < 2; ++i) {
      const uint32_t side = slot[i];
      if (side == UINT32_MAX) continue;
      const Triangle& c = (*coarse_)[side >> 2];
      const uint32_t j = side & 3;
      if (c[j] != x) continue;
      found = c[(j + 2) % 3];
      if (side_out) *side_out = side;
    }
    return found;
  }
  std::vector<uint32_t>& list_of(uint32_t v) {
    auto [it, fresh] = boundary_slot_.emplace(v, static_cast<uint32_t>(boundary_lists_.size()));
    if (fresh) boundary_lists_.emplace_back();
    return boundary_lists_[it->second];
  }

  const std::vector<Triangle>* coarse_ = nullptr;
  const std::vector<Triangle>* fine_ = nullptr;
  uint32_t coarse_n_ = 0;
  std::vector<uint32_t> edge_tri_;  // per vertex of the level: the (up to two) sides t << 2 | j of its edge, ascending
  std::vector<uint32_t> valence_;
  std::vector<uint8_t> on_boundary_;
  std::vector<std::array<uint32_t, 3>> boundary_edges_;  // (start, triangle, end)
  std::unordered_map<uint32_t, uint32_t> boundary_slot_, fan_slot_;
  std::vector<std::vector<uint32_t>> boundary_lists_;
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> fans_;
  uint32_t side_c_ = UINT32_MAX, side_d_ = UINT32_MAX;
};

// The coarse mesh of every level carried from the base in closed form, for meshes in subdivide()'s
// layout. A side t << 2 | j is triangle t's edge from corner j to corner j + 1; its twin is the other
// triangle's side on that edge, which runs the other way. Level 0's twins come from sorting the
// base's edges. The children of t are 4t..4t+3 and the halves of side j are side j of child j (from
// corner j) and of child j + 1, so across the coarse twin (t', j') they meet side j' of children
// j' + 1 and j' of t'; the middle child's sides meet the corner children's inner ones. Each level's
// twins thus follow from the last's in one pass, with no search, and so do the rest: a vertex keeps its
// valence (the base's; 6 inside and 4 on the boundary for every later vertex) and its place on the
// boundary, a boundary edge's halves replace it in its ends' boundary neighbours, and a corner of t is
// the same corner of its child there. Serves the meshes whose every edge has one or two triangles,
// running opposite ways, and whose vertices have at most two boundary edges each, where every answer is
// the one Coarse gives (tested); SplitAdjacency serves the others.
class CarriedAdjacency {
 public:
  static constexpr uint32_t kNone = UINT32_MAX;

  // Level 0 from the base; false when the base is not one this serves.
  bool start(const SemiRegularMesh& mesh) {
    const std::vector<Triangle>& base = mesh.faces[0];
    const uint32_t n0 = mesh.level_end[0];
    if (base.size() >= (size_t{1} << 26)) return false;
    valence_.assign(n0, 0);
    boundary_.assign(n0, 0);
    fan_size_.assign(n0, 0);
    twin_.assign(4 * base.size(), kNone);
    boundary_pairs_.clear();
    std::vector<std::pair<uint64_t, uint32_t>> sides;  // (edge, side), sorted: each edge's sides together
    sides.reserve(3 * base.size());
    for (size_t t = 0; t < base.size(); ++t) {
      const Triangle& c = base[t];
      if (c[0] == c[1] || c[1] == c[2] || c[2] == c[0] || c[0] >= n0 || c[1] >= n0 || c[2] >= n0) return false;
      for (uint32_t j = 0; j < 3; ++j) {
        sides.push_back({edge_key(c[j], c[(j + 1) % 3]), side_id(t, j)});
        ++fan_size_[c[j]];
      }
    }
    std::sort(sides.begin(), sides.end());
    for (size_t i = 0; i < sides.size();) {
      size_t end = i + 1;
      while (end < sides.size() && sides[end].first == sides[i].first) ++end;
      const auto x = static_cast<uint32_t>(sides[i].first >> 32), y = static_cast<uint32_t>(sides[i].first);
      ++valence_[x];
      ++valence_[y];
      if (end - i == 1) {
        boundary_[x] = boundary_[y] = 1;
        if (!add_boundary_neighbour(x, y) || !add_boundary_neighbour(y, x)) return false;
      } else if (end - i == 2) {
        const uint32_t s = sides[i].second, u = sides[i + 1].second;
        if (base[s >> 2][s & 3] == base[u >> 2][u & 3]) return false;  // both run the same way
        twin_[s] = u;
        twin_[u] = s;
      } else {
        return false;
      }
      i = end;
    }
    // A corner of every interior vertex of valence other than 6, whose ring Zorin's stencils read.
    corner_side_.assign(n0, kNone);
    extraordinary_.clear();
    for (size_t t = 0; t < base.size(); ++t)
      for (uint32_t j = 0; j < 3; ++j) {
        const uint32_t v = base[t][j];
        if (valence_[v] != 6 && !boundary_[v] && corner_side_[v] == kNone) {
          corner_side_[v] = side_id(t, j);
          extraordinary_.push_back(v);
        }
      }
    return true;
  }

  // Level k's new vertices from the split of level k - 1 (whose twins these are); false when level k
  // is not laid out as subdivide() lays it out. `check_layout` false: the caller vouches that it is
  // (the mesh is subdivide()'s own), and only the new vertices' range is checked of each split.
  bool build(const SemiRegularMesh& mesh, int k, bool check_layout) {
    const std::vector<Triangle>& coarse = mesh.faces[static_cast<size_t>(k - 1)];
    const std::vector<Triangle>& fine = mesh.faces[static_cast<size_t>(k)];
    const uint32_t coarse_n = mesh.level_end[static_cast<size_t>(k - 1)], fine_n = mesh.level_end[static_cast<size_t>(k)];
    const size_t faces = coarse.size();
    if (fine.size() != 4 * faces || twin_.size() != 4 * faces || fine_n < coarse_n || valence_.size() != coarse_n) return false;
    coarse_ = &coarse;
    coarse_n_ = coarse_n;
    side_of_.assign(fine_n - coarse_n, kNone);
    for (size_t t = 0; t < faces; ++t) {
      if (check_layout) {
        if (!split_as_subdivide(mesh, fine, t, coarse[t], coarse_n, fine_n)) return false;
      } else {
        for (const uint32_t m : fine[4 * t + 3])
          if (m < coarse_n || m >= fine_n) return false;
      }
      for (uint32_t j = 0; j < 3; ++j) {
        // The edge's vertex is set by its first side in triangle order and found again by its twin.
        const uint32_t side = side_id(t, j), twin = twin_[side];
        uint32_t& slot = side_of_[fine[4 * t + 3][j] - coarse_n];
        if (twin != kNone && (twin >> 2) < t) {
          if (slot != twin) return false;
        } else {
          if (slot != kNone) return false;
          slot = side;
        }
      }
    }
    valence_.resize(fine_n);
    boundary_.resize(fine_n);
    for (uint32_t i = 0; i < fine_n - coarse_n; ++i) {
      if (side_of_[i] == kNone) return false;
      const bool edge = twin_[side_of_[i]] == kNone;
      boundary_[coarse_n + i] = edge ? 1 : 0;
      valence_[coarse_n + i] = edge ? 4 : 6;
    }
    return true;
  }

  // After level k's stencils: the twins, boundary neighbours and corners of level k.
  void advance(const SemiRegularMesh& mesh, int k) {
    const std::vector<Triangle>& coarse = mesh.faces[static_cast<size_t>(k - 1)];
    const size_t faces = coarse.size();
    next_twin_.resize(16 * faces);
    for (size_t t = 0; t < faces; ++t) {
      uint32_t* child = next_twin_.data() + 16 * t;  // child c's sides at 4c..4c+2
      for (uint32_t j = 0; j < 3; ++j) {
        const uint32_t twin = twin_[side_id(t, j)];
        const uint32_t first = 4 * j + j, second = 4 * ((j + 1) % 3) + j;
        if (twin == kNone) {
          child[first] = child[second] = kNone;
        } else {
          const size_t u = twin >> 2;
          const uint32_t i = twin & 3;
          child[first] = side_id(4 * u + (i + 1) % 3, i);
          child[second] = side_id(4 * u + i, i);
        }
      }
      // Inner edges: child 0 side 1, child 1 side 2 and child 2 side 0 against the middle child's 2, 0, 1.
      child[4 * 0 + 1] = side_id(4 * t + 3, 2), child[4 * 3 + 2] = side_id(4 * t, 1);
      child[4 * 1 + 2] = side_id(4 * t + 3, 0), child[4 * 3 + 0] = side_id(4 * t + 1, 2);
      child[4 * 2 + 0] = side_id(4 * t + 3, 1), child[4 * 3 + 1] = side_id(4 * t + 2, 0);
      child[3] = child[7] = child[11] = child[15] = kNone;
    }
    // The halves of each boundary edge (x, y) split by m: m's neighbours are x and y, which see m instead.
    for (uint32_t i = 0; i < side_of_.size(); ++i) {
      const uint32_t s = side_of_[i];
      if (twin_[s] != kNone) continue;
      const Triangle& c = coarse[s >> 2];
      const uint32_t x = c[s & 3], y = c[((s & 3) + 1) % 3], m = coarse_n_ + i;
      boundary_pairs_[m] = {x, y};
      replace_boundary_neighbour(x, y, m);
      replace_boundary_neighbour(y, x, m);
    }
    twin_.swap(next_twin_);
    for (uint32_t v : extraordinary_) {
      const uint32_t s = corner_side_[v];
      corner_side_[v] = side_id(4 * size_t{s >> 2} + (s & 3), s & 3);
    }
  }

  uint32_t valence(uint32_t v) const { return valence_[v]; }
  bool boundary(uint32_t v) const { return boundary_[v] != 0; }
  // The (at most two) boundary neighbours of a vertex.
  struct Neighbours {
    std::array<uint32_t, 2> v{kNone, kNone};
    const uint32_t* begin() const { return v.data(); }
    const uint32_t* end() const { return v.data() + (v[0] == kNone ? 0 : v[1] == kNone ? 1 : 2); }
  };
  Neighbours boundary_neighbours(uint32_t v) const {
    auto it = boundary_pairs_.find(v);
    return it == boundary_pairs_.end() ? Neighbours{} : Neighbours{it->second};
  }
  // Neighbours of v in CCW order from s0, as ring_of_fan gives them: the fan walked from a corner of v,
  // each triangle (v, next, prev) followed by the one across its side (prev, v).
  std::vector<uint32_t> ring(uint32_t v, uint32_t s0) const {
    if (v >= corner_side_.size() || corner_side_[v] == kNone) return {};
    std::vector<uint32_t> next;
    uint32_t s = corner_side_[v];
    for (uint32_t i = 0; i < fan_size_[v]; ++i) {
      const Triangle& c = (*coarse_)[s >> 2];
      next.push_back(c[((s & 3) + 1) % 3]);
      s = twin_[(s & ~3u) | ((s & 3) + 2) % 3];
      if (s == kNone) return {};
      if (s == corner_side_[v]) {
        if (next.size() != fan_size_[v]) return {};  // one of several fans at v
        const auto at = std::find(next.begin(), next.end(), s0);
        if (at == next.end()) return {};
        std::rotate(next.begin(), at, next.end());
        return next;
      }
    }
    return {};
  }
  void across(uint32_t odd, uint32_t a, uint32_t /*b*/, uint32_t& c, uint32_t& d) {
    const uint32_t s = side_of_[odd - coarse_n_], twin = twin_[s];
    const bool forward = (*coarse_)[s >> 2][s & 3] == a;
    side_c_ = forward ? s : twin;
    side_d_ = forward ? twin : s;
    c = apex(side_c_);
    d = apex(side_d_);
  }
  // After across(): the apexes across the other two sides of each of the edge's triangles.
  void wings(uint32_t, uint32_t, uint32_t, uint32_t, uint32_t w[4]) const {
    w[0] = apex(twin_[turn(side_c_, 1)]), w[1] = apex(twin_[turn(side_c_, 2)]);
    w[2] = apex(twin_[turn(side_d_, 1)]), w[3] = apex(twin_[turn(side_d_, 2)]);
  }

 private:
  static uint32_t turn(uint32_t side, uint32_t by) { return (side & ~3u) | ((side & 3) + by) % 3; }
  // The corner of side's triangle that is not on the side.
  uint32_t apex(uint32_t side) const { return side == kNone ? kNone : (*coarse_)[side >> 2][((side & 3) + 2) % 3]; }
  bool add_boundary_neighbour(uint32_t v, uint32_t n) {
    auto& pair = boundary_pairs_.try_emplace(v, std::array<uint32_t, 2>{kNone, kNone}).first->second;
    if (pair[0] == kNone) pair[0] = n;
    else if (pair[1] == kNone) pair[1] = n;
    else return false;
    return true;
  }
  void replace_boundary_neighbour(uint32_t v, uint32_t from, uint32_t to) {
    auto& pair = boundary_pairs_[v];
    if (pair[0] == from) pair[0] = to;
    else if (pair[1] == from) pair[1] = to;
  }

  const std::vector<Triangle>* coarse_ = nullptr;
  uint32_t coarse_n_ = 0;
  std::vector<uint32_t> twin_, next_twin_;  // per side t << 2 | j of the coarse level (j = 3 unused)
  std::vector<uint32_t> side_of_;           // per vertex of the level: a side of its edge
  std::vector<uint32_t> valence_;
  std::vector<uint8_t> boundary_;
  std::vector<uint32_t> fan_size_;          // per base vertex: its triangles (the same at every level)
  std::vector<uint32_t> corner_side_;       // per base vertex: a side from it, if extraordinary
  std::vector<uint32_t> extraordinary_;
  std::unordered_map<uint32_t, std::array<uint32_t, 2>> boundary_pairs_;
  uint32_t side_c_ = kNone, side_d_ = kNone;
};

// The prediction stencils and update sets of one level, from its coarse mesh's adjacency `cm`
// (Coarse or SplitAdjacency, which answer alike).
template <class Adjacency>
void build_level(const SemiRegularMesh& mesh, int k, double update_weight, Adjacency& cm, ButterflyWavelet::Level& L) {
  using Odd = ButterflyWavelet::Odd;
  const uint32_t coarse_n = mesh.level_end[static_cast<size_t>(k - 1)];
  const uint32_t fine_n = mesh.level_end[static_cast<size_t>(k)];
  // Is vertex x an end of curve c (a corner, which may be listed under another curve)?
  auto curve_end = [&](uint32_t x, int c) { return mesh.corner[x] != 0 || mesh.curve[x] != c; };
  // Weight lists: each fixed rule's stored on first use, Zorin's per (valence of the first centre, of
  // the second or 0).
  enum Rule { kButterfly, kBoundary, kMidpoint, kCurve4, kCurve3, kRules };
  std::array<int64_t, kRules> rule_at;
  rule_at.fill(-1);
  std::map<std::pair<size_t, size_t>, uint32_t> zorin_at;
  auto rule = [&](Rule r, std::initializer_list<double> w) {
    if (rule_at[r] < 0) {
      rule_at[r] = static_cast<int64_t>(L.weights.size());
      L.weights.insert(L.weights.end(), w);
    }
    return static_cast<uint32_t>(rule_at[r]);
  };
  // Terms are appended a stencil at a time (one capacity check per stencil, not per term).
  // (push_back into the reserved capacity: an insert per stencil costs a call to memmove)
  auto terms = [&](std::initializer_list<uint32_t> list) {
    for (uint32_t v : list) L.term_vertex.push_back(v);
  };
  auto term = [&](uint32_t v) { L.term_vertex.push_back(v); };
  L.odd.reserve(fine_n - coarse_n);
  L.term_vertex.reserve(8 * size_t{fine_n - coarse_n});  // the regular butterfly's count
  for (uint32_t v = coarse_n; v < fine_n; ++v) {
    Odd o;
    o.vertex = v;
    o.a = mesh.parents[v][0];
    o.b = mesh.parents[v][1];
    o.first = static_cast<uint32_t>(L.term_vertex.size());
    const uint32_t a = o.a, b = o.b;
    const int c = mesh.curve[v];
    if (c >= 0) {
      // Along the curve: the curve neighbours beyond a and b, unless a or b ends the curve.
      o.curve = true;
      uint32_t prev = UINT32_MAX, next = UINT32_MAX;
      if (!curve_end(a, c))
        for (uint32_t n : cm.boundary_neighbours(a))
          if (n != b && mesh.curve[n] >= 0) prev = n;
      if (!curve_end(b, c))
        for (uint32_t n : cm.boundary_neighbours(b))
          if (n != a && mesh.curve[n] >= 0) next = n;
      if (prev != UINT32_MAX && next != UINT32_MAX) {
        terms({a, b, prev, next});
        o.weights = rule(kCurve4, {9.0 / 16, 9.0 / 16, -1.0 / 16, -1.0 / 16});
      } else if (prev != UINT32_MAX || next != UINT32_MAX) {
        // Terms in the order of their roles (the parent inside the curve, the end, the one beyond),
        // which both patches of a seam agree on whatever their vertex numbering.
        if (prev != UINT32_MAX)
          terms({a, b, prev});
        else
          terms({b, a, next});
        o.weights = rule(kCurve3, {3.0 / 4, 3.0 / 8, -1.0 / 8});
      } else {
        terms({a, b});
        o.weights = rule(kMidpoint, {0.5, 0.5});
      }
    } else {
      uint32_t cv = UINT32_MAX, dv = UINT32_MAX;
      cm.across(v, a, b, cv, dv);
      o.c = cv == UINT32_MAX ? -1 : static_cast<int32_t>(cv);
      o.d = dv == UINT32_MAX ? -1 : static_cast<int32_t>(dv);
      const bool both = cv != UINT32_MAX && dv != UINT32_MAX;
      const uint32_t va = cm.valence(a), vb = cm.valence(b);
      const bool interior = !cm.boundary(a) && !cm.boundary(b);
      bool done = false;
      if (both && interior && va == 6 && vb == 6) {
        // The wings: the apexes of the triangles across the four outer edges of (a, b, c) and (b, a, d).
        uint32_t w[4];
        cm.wings(a, b, cv, dv, w);
        if (w[0] != UINT32_MAX && w[1] != UINT32_MAX && w[2] != UINT32_MAX && w[3] != UINT32_MAX) {
          terms({a, b, cv, dv, w[0], w[1], w[2], w[3]});
          o.weights = rule(kButterfly, {0.5, 0.5, 0.125, 0.125, -1.0 / 16, -1.0 / 16, -1.0 / 16, -1.0 / 16});
          done = true;
        }
      }
      if (!done && both && interior && (va != 6 || vb != 6)) {
        // Zorin: the stencil of the extraordinary end (the mean of both when both are).
        std::vector<uint32_t> rings[2];
        uint32_t centres[2];
        size_t stencils = 0;
        for (const auto& [centre, other] : {std::pair{a, b}, std::pair{b, a}})
          if (cm.valence(centre) != 6) {
            centres[stencils] = centre;
            rings[stencils++] = cm.ring(centre, other);
          }
        bool ok = true;
        for (size_t s = 0; s < stencils; ++s) ok &= rings[s].size() >= 3;
        if (ok) {
          const auto key = std::make_pair(rings[0].size(), stencils == 2 ? rings[1].size() : size_t{0});
          auto [it, added] = zorin_at.emplace(key, static_cast<uint32_t>(L.weights.size()));
          const double share = 1.0 / static_cast<double>(stencils);
          for (size_t s = 0; s < stencils; ++s) {
            term(centres[s]);
            L.term_vertex.insert(L.term_vertex.end(), rings[s].begin(), rings[s].end());
            if (!added) continue;
            L.weights.push_back(0.75 * share);
            for (double w : zorin_weights(static_cast<int>(rings[s].size()))) L.weights.push_back(w * share);
          }
          o.weights = it->second;
          done = true;
        }
      }
      if (!done && both) {
        terms({a, b, cv, dv});
        o.weights = rule(kBoundary, {3.0 / 8, 3.0 / 8, 1.0 / 8, 1.0 / 8});
        done = true;
      }
      if (!done) {
        terms({a, b});
        o.weights = rule(kMidpoint, {0.5, 0.5});
      }
    }
    o.count = static_cast<uint32_t>(L.term_vertex.size()) - o.first;
    L.odd.push_back(o);
  }
  // Update: interior coarse vertices from all their new neighbours, curve vertices from their two
  // curve neighbours, curve ends not at all.
  if (update_weight != 0) {
    // Each coarse vertex's new neighbours in level order (rows of odd indices by coarse vertex).
    auto updates = [&](const Odd& o, uint32_t e) { return mesh.curve[e] < 0 || (o.curve && mesh.curve[o.vertex] == mesh.curve[e]); };
    // Scratch kept per thread: the decoders build stencils tile after tile, and fresh memory costs a
    // page fault per 4 KiB.
    thread_local std::vector<uint32_t> first;
    thread_local std::vector<uint32_t> around;
    group_into_rows(coarse_n, [&](auto&& emit) {
      for (uint32_t i = 0; i < L.odd.size(); ++i)
        for (uint32_t e : {L.odd[i].a, L.odd[i].b})
          if (updates(L.odd[i], e)) emit(e, i);
    }, first, around);
    // Filled through indices into tables sized for the most they can hold, then cut to size: no
    // capacity checks in the loop.
    L.update_vertex.resize(coarse_n);
    L.update_weight.resize(coarse_n);
    L.update_begin.resize(size_t{coarse_n} + 1);
    L.update_odd.resize(around.size());
    size_t groups = 0, terms_used = 0;
    L.update_begin[0] = 0;
    for (uint32_t e = 0; e < coarse_n; ++e) {
      const size_t count = first[e + 1] - first[e];
      if (count == 0) continue;
      if (!(mesh.curve[e] >= 0 && (mesh.corner[e] || count != 2))) {  // curve ends are not updated
        L.update_vertex[groups] = e;
        L.update_weight[groups] = update_weight / static_cast<double>(count);
        for (uint32_t m = first[e]; m < first[e + 1]; ++m) L.update_odd[terms_used++] = around[m];
        L.update_begin[++groups] = static_cast<uint32_t>(terms_used);
      }
    }
    L.update_vertex.resize(groups);
    L.update_weight.resize(groups);
    L.update_begin.resize(groups + 1);
    L.update_odd.resize(terms_used);
  }
}

}  // namespace

ButterflyWavelet::ButterflyWavelet(const SemiRegularMesh& mesh, double update_weight, Stencils stencils) : mesh_(mesh) {
  const int levels = static_cast<int>(mesh.level_end.size()) - 1;
  levels_.resize(static_cast<size_t>(std::max(0, levels)));
  // Their tables are scratch (see build_level's).
  thread_local CarriedAdjacency carried;
  thread_local SplitAdjacency split;
  const bool uniform = mesh.hierarchy.empty();
  const bool closed_form = stencils == Stencils::closed_form || stencils == Stencils::closed_form_of_subdivide;
  bool carry = closed_form && uniform && levels >= 1 && !mesh.faces.empty() && carried.start(mesh);
  for (int k = 1; k <= levels; ++k) {
    Level& L = levels_[static_cast<size_t>(k - 1)];
    const uint32_t coarse_n = mesh.level_end[static_cast<size_t>(k - 1)];
    const uint32_t fine_n = mesh.level_end[static_cast<size_t>(k)];
    const bool split_layout = uniform && mesh.faces.size() > static_cast<size_t>(k);
    if (carry && split_layout && carried.build(mesh, k, stencils != Stencils::closed_form_of_subdivide)) {
      build_level(mesh, k, update_weight, carried, L);
      ++levels_from_split_;
      ++levels_carried_;
      if (k < levels) carried.advance(mesh, k);
      continue;
    }
    carry = false;  // the next levels need this level's twins
    if (stencils != Stencils::from_fans && split_layout &&
        split.build(mesh, mesh.faces[static_cast<size_t>(k - 1)], mesh.faces[static_cast<size_t>(k)], coarse_n, fine_n)) {
      build_level(mesh, k, update_weight, split, L);
      ++levels_from_split_;
      continue;
    }
    const std::vector<Triangle>& tris = mesh.hierarchy.empty() ? mesh.faces[static_cast<size_t>(k - 1)] : mesh.hierarchy[static_cast<size_t>(k - 1)];
    Coarse cm(tris, coarse_n);
    build_level(mesh, k, update_weight, cm, L);
  }
}

Vec3d ButterflyWavelet::predict(const Level& L, const Odd& o, const std::vector<Vec3d>& x) {
  // Summed in pairs, (t0 + t1) + (t2 + t3) + ...: with the curve rules' term order, the two patches of a
  // seam, which may see a and b (and the neighbours beyond them) swapped, add the same numbers in an
  // order that floating-point addition's commutativity makes equal.
  const uint32_t* t = L.term_vertex.data() + o.first;
  const double* w = L.weights.data() + o.weights;
  Vec3d p{};
  uint32_t j = 0;
  for (; j + 1 < o.count; j += 2) p += x[t[j]] * w[j] + x[t[j + 1]] * w[j + 1];
  if (j < o.count) p += x[t[j]] * w[j];
  return p;
}

void ButterflyWavelet::apply_update(const Level& L, const std::vector<Vec3d>& world, std::vector<Vec3d>& x, double sign) {
  // Each vertex's whole update is summed first, then added: a curve vertex's two terms then give the
  // same sum in either order, on both patches of a seam.
  for (size_t g = 0; g < L.update_vertex.size(); ++g) {
    Vec3d u{};
    for (uint32_t j = L.update_begin[g]; j < L.update_begin[g + 1]; ++j) u = u + world[L.update_odd[j]] * L.update_weight[g];
    x[L.update_vertex[g]] += u * sign;
  }
}

std::array<Vec3d, 3> detail_frame(bool curve, const Vec3d& a, const Vec3d& b, const Vec3d* c, const Vec3d* d) {
  const Vec3d chord = b - a;
  if (curve) {
    Vec3d t = normalized(chord);
    if (!(length(t) > 0)) t = {1, 0, 0};
    const Vec3d axis = std::fabs(t.x) <= std::fabs(t.y) && std::fabs(t.x) <= std::fabs(t.z) ? Vec3d{1, 0, 0}
                       : std::fabs(t.y) <= std::fabs(t.z)                                  ? Vec3d{0, 1, 0}
                                                                                          : Vec3d{0, 0, 1};
    const Vec3d n = normalized(cross(t, axis));
    return {n, t, cross(n, t)};
  }
  Vec3d n{};
  if (c) n += normalized(cross(b - a, *c - a));
  if (d) n += normalized(cross(a - b, *d - b));
  n = normalized(n);
  if (!(length(n) > 0)) n = {0, 0, 1};
  Vec3d t = chord - n * dot(n, chord);
  t = normalized(t);
  if (!(length(t) > 0)) t = normalized(cross(n, std::fabs(n.x) < 0.9 ? Vec3d{1, 0, 0} : Vec3d{0, 1, 0}));
  return {n, t, cross(n, t)};
}

std::array<Vec3d, 3> ButterflyWavelet::frame(const Odd& o, const std::vector<Vec3d>& x) const {
  return detail_frame(o.curve, x[o.a], x[o.b], o.c >= 0 ? &x[static_cast<uint32_t>(o.c)] : nullptr, o.d >= 0 ? &x[static_cast<uint32_t>(o.d)] : nullptr);
}

ButterflyWavelet::Prediction ButterflyWavelet::prediction(int k, size_t i, const std::vector<Vec3d>& x) const {
  const Level& L = levels_[static_cast<size_t>(k - 1)];
  const Odd& o = L.odd[i];
  return {o.vertex, o.curve, predict(L, o, x), frame(o, x)};
}

WaveletCoefficients ButterflyWavelet::forward(const std::vector<Vec3d>& positions) const {
  WaveletCoefficients c;
  std::vector<Vec3d> x = positions;
  c.details.resize(levels_.size());
  std::vector<Vec3d> world;
  for (int k = static_cast<int>(levels_.size()); k >= 1; --k) {
    const Level& L = levels_[static_cast<size_t>(k - 1)];
    world.assign(L.odd.size(), Vec3d{});
    for (size_t i = 0; i < L.odd.size(); ++i) {
      const Odd& o = L.odd[i];
      world[i] = x[o.vertex] - predict(L, o, x);
    }
    apply_update(L, world, x, +1.0);
    auto& out = c.details[static_cast<size_t>(k - 1)];
    out.resize(L.odd.size());
    for (size_t i = 0; i < L.odd.size(); ++i) {
      const auto f = frame(L.odd[i], x);
      out[i] = {dot(world[i], f[0]), dot(world[i], f[1]), dot(world[i], f[2])};
    }
  }
  const uint32_t n0 = mesh_.level_end.empty() ? 0 : mesh_.level_end[0];
  c.base.assign(x.begin(), x.begin() + n0);
  return c;
}

std::vector<Vec3d> ButterflyWavelet::inverse(const WaveletCoefficients& c, int level) const {
  level = std::clamp(level, 0, static_cast<int>(levels_.size()));
  std::vector<Vec3d> x;
  x.reserve(mesh_.level_end[static_cast<size_t>(level)]);  // inverse_level() grows it level by level
  x.assign(c.base.begin(), c.base.end());
  x.resize(mesh_.level_end[0]);
  for (int k = 1; k <= level; ++k)
    inverse_level(k, static_cast<size_t>(k - 1) < c.details.size() ? &c.details[static_cast<size_t>(k - 1)] : nullptr, x);
  return x;
}

void ButterflyWavelet::inverse_level(int k, const std::vector<Vec3d>* d, std::vector<Vec3d>& x, std::vector<Vec3d>* normals) const {
  const Level& L = levels_.at(static_cast<size_t>(k - 1));
  x.resize(mesh_.level_end[static_cast<size_t>(k)]);
  const bool have = d && d->size() == L.odd.size();
  thread_local std::vector<Vec3d> world;
  world.assign(L.odd.size(), Vec3d{});
  if (normals) normals->assign(L.odd.size(), Vec3d{});
  for (size_t i = 0; i < L.odd.size(); ++i) {
    // A zero detail (most of the finest levels') is a zero vector in any frame: no frame needed.
    // Every decoder takes this shortcut, so they agree to the bit, the sign of zero included.
    const bool zero = !have || ((*d)[i].x == 0 && (*d)[i].y == 0 && (*d)[i].z == 0);
    if (zero && !(normals && !L.odd[i].curve)) continue;
    const auto f = frame(L.odd[i], x);
    if (normals && !L.odd[i].curve) (*normals)[i] = f[0];
    if (zero) continue;
    const Vec3d& q = (*d)[i];
    world[i] = f[0] * q.x + f[1] * q.y + f[2] * q.z;
  }
  apply_update(L, world, x, -1.0);
  for (size_t i = 0; i < L.odd.size(); ++i) {
    const Odd& o = L.odd[i];
    x[o.vertex] = predict(L, o, x) + world[i];
  }
}

}  // namespace ooc::codec
