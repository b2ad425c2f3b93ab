#include "codec/subdivision.h"

#include <algorithm>
#include <array>
#include <unordered_map>

#include "codec/edge_map.h"
#include "ooc/radix_sort.h"

namespace ooc::codec {

int32_t BaseTopology::slot_of(uint32_t a, uint32_t b) const {
  const uint64_t k = edge_key(a, b);
  auto it = std::lower_bound(curve_edges.begin(), curve_edges.end(), std::make_pair(k, INT32_MIN));
  return it != curve_edges.end() && it->first == k ? it->second : -1;
}

std::vector<uint64_t> boundary_edges(const std::vector<Triangle>& triangles) {
  std::vector<uint64_t> all;
  all.reserve(triangles.size() * 3);
  for (const Triangle& t : triangles)
    for (int k = 0; k < 3; ++k) all.push_back(edge_key(t[k], t[(k + 1) % 3]));
  radix_sort(all);
  std::vector<uint64_t> out;
  for (size_t i = 0; i < all.size();) {
    size_t j = i;
    while (j < all.size() && all[j] == all[i]) ++j;
    if (j - i == 1) out.push_back(all[i]);
    i = j;
  }
  return out;
}

// V(k+1) = V(k) + E(k), E(k+1) = 2 E(k) + 3 F(k), F(k+1) = 4 F(k); E(0) counted, so that a
// non-manifold edge counts once.
std::vector<uint32_t> level_sizes(uint32_t vertices, const std::vector<Triangle>& triangles, int levels) {
  std::vector<uint64_t> keys;
  keys.reserve(3 * triangles.size());
  for (const Triangle& t : triangles)
    for (int k = 0; k < 3; ++k) keys.push_back(edge_key(t[k], t[(k + 1) % 3]));
  radix_sort(keys);
  const uint64_t edges = static_cast<uint64_t>(std::unique(keys.begin(), keys.end()) - keys.begin());
  return level_sizes(vertices, edges, triangles.size(), levels);
}

std::vector<uint32_t> level_sizes(uint64_t vertices, uint64_t edges, uint64_t triangles, int levels) {
  uint64_t v = vertices, e = edges, f = triangles;
  std::vector<uint32_t> end{static_cast<uint32_t>(v)};
  for (int k = 1; k <= levels; ++k) {
    v += e;
    const uint64_t e_next = 2 * e + 3 * f;
    f *= 4;
    e = e_next;
    end.push_back(v > UINT32_MAX ? UINT32_MAX : static_cast<uint32_t>(v));
  }
  return end;
}

namespace {

// Whether no triangle repeats a vertex or names one past `vertices` and no two triangles have the same
// three vertices: then every edge of every level is found structurally (an edge's two halves, a
// triangle's three inner edges) and no two of them share their ends, which is what lets subdivide()
// go without hashing.
bool simple_triangles(const std::vector<Triangle>& triangles, uint32_t vertices) {
  std::vector<std::array<uint32_t, 3>> sorted(triangles.size());
  for (size_t i = 0; i < triangles.size(); ++i) {
    std::array<uint32_t, 3> t = triangles[i];
    std::sort(t.begin(), t.end());
    if (t[0] == t[1] || t[1] == t[2] || t[2] >= vertices) return false;
    sorted[i] = t;
  }
  std::sort(sorted.begin(), sorted.end());
  return std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end();
}

// Positions and curve parameters of every vertex, zero, unless the caller keeps them elsewhere.
void zero_positions(SemiRegularMesh& m, Positions positions) {
  if (positions == Positions::none) return;
  m.positions.assign(m.parents.size(), Vec3f{});
  m.param.assign(m.parents.size(), 0.0);
}

// Level 0 of the subdivision of `base`: its vertices (their own parents), curve slots (a vertex on
// several curves takes the smallest slot, a corner the first listed), corners and triangles.
SemiRegularMesh level_zero(const BaseTopology& base, int levels) {
  SemiRegularMesh m;
  const uint32_t n0 = base.vertices;
  m.levels = levels;
  m.parents.resize(n0);
  for (uint32_t v = 0; v < n0; ++v) m.parents[v] = {v, v};
  m.curve.assign(n0, -1);
  m.corner.assign(base.corner.begin(), base.corner.end());
  m.corner.resize(n0, 0);
  for (const auto& [k, slot] : base.curve_edges) {
    const auto a = static_cast<uint32_t>(k >> 32), b = static_cast<uint32_t>(k);
    for (uint32_t v : {a, b})
      if (v < n0 && (m.curve[v] < 0 || (!m.corner[v] && slot < m.curve[v]))) m.curve[v] = slot;
  }
  m.base = base.triangles;
  m.faces = {base.triangles};
  m.level_end = {n0};
  return m;
}

// subdivide() for simple triangles: the same numbering, slots and faces, with the edges of a level
// numbered instead of hashed. Level 0's edges by sorting; a coarse edge e with ends lo < hi splits
// into 2e (lo's half) and 2e + 1 (hi's), and triangle t adds the inner edges 2E + 3t + {0, 1, 2}
// (ab-ca, ab-bc, bc-ca).
SemiRegularMesh subdivide_simple(const BaseTopology& base, int levels, Positions positions) {
  SemiRegularMesh m = level_zero(base, levels);
  const uint32_t n0 = base.vertices;
  // Level 0: per triangle corner k, the edge (t[k], t[k + 1]).
  const size_t f0 = base.triangles.size();
  std::vector<uint32_t> tri_edge(3 * f0);
  std::vector<uint32_t> edge_lo;
  std::vector<int32_t> edge_slot;
  {
    // (edge key, corner) in key then corner order: a counting sort by the low vertex, then each low
    // vertex's edges sorted on their own (a handful, but a fan may give one vertex thousands). A tile's
    // base has a few hundred edges, and std::sort of them all was a tenth of parsing a tile.
    std::vector<uint32_t> first(size_t{n0} + 1, 0);
    for (const Triangle& t : base.triangles)
      for (int k = 0; k < 3; ++k) ++first[std::min(t[size_t(k)], t[size_t((k + 1) % 3)]) + 1];
    for (uint32_t v = 0; v < n0; ++v) first[v + 1] += first[v];
    std::vector<std::pair<uint64_t, uint32_t>> keys(3 * f0);
    for (size_t t = 0; t < f0; ++t)
      for (int k = 0; k < 3; ++k) {
        const uint64_t key = edge_key(base.triangles[t][size_t(k)], base.triangles[t][size_t((k + 1) % 3)]);
        keys[first[key >> 32]++] = {key, uint32_t(3 * t + size_t(k))};
      }
    // first[v] now ends v's run.
    for (uint32_t v = 0; v < n0; ++v) std::sort(keys.begin() + (v == 0 ? 0 : first[v - 1]), keys.begin() + first[v]);
    for (size_t i = 0; i < keys.size(); ++i) {
      if (i == 0 || keys[i].first != keys[i - 1].first) {
        edge_lo.push_back(static_cast<uint32_t>(keys[i].first >> 32));
        edge_slot.push_back(base.slot_of(static_cast<uint32_t>(keys[i].first >> 32), static_cast<uint32_t>(keys[i].first)));
      }
      tri_edge[keys[i].second] = static_cast<uint32_t>(edge_lo.size() - 1);
    }
  }
  const uint32_t total = level_sizes(n0, edge_lo.size(), f0, levels).back();
  if (total != UINT32_MAX) {
    m.parents.reserve(total);
    m.corner.reserve(total);
    m.curve.reserve(total);
  }
  for (int level = 1; level <= levels; ++level) {
    const std::vector<Triangle>& coarse = m.faces.back();
    const size_t edges = edge_lo.size(), faces = coarse.size();
    // The finest level's edges split nothing: their tables are not built.
    const bool last = level == levels;
    std::vector<uint32_t> mid(edges, UINT32_MAX);
    std::vector<uint32_t> fine_lo(last ? 0 : 2 * edges + 3 * faces);
    std::vector<int32_t> fine_slot(last ? 0 : 2 * edges + 3 * faces, -1);
    std::vector<uint32_t> fine_tri_edge(last ? 0 : 12 * faces);
    std::vector<Triangle> fine;
    fine.reserve(faces * 4);
    auto split = [&](uint32_t e, uint32_t a, uint32_t b) {
      if (mid[e] != UINT32_MAX) return mid[e];
      const auto v = static_cast<uint32_t>(m.parents.size());
      mid[e] = v;
      m.parents.push_back({std::min(a, b), std::max(a, b)});
      m.corner.push_back(0);
      m.curve.push_back(edge_slot[e]);
      if (last) return v;
      // Both halves run from an old vertex to the new one, which has the larger index.
      fine_lo[2 * e] = edge_lo[e];
      fine_lo[2 * e + 1] = std::max(a, b);
      fine_slot[2 * e] = fine_slot[2 * e + 1] = edge_slot[e];
      return v;
    };
    for (size_t t = 0; t < faces; ++t) {
      const Triangle& c = coarse[t];
      const uint32_t e01 = tri_edge[3 * t], e12 = tri_edge[3 * t + 1], e20 = tri_edge[3 * t + 2];
      const uint32_t ab = split(e01, c[0], c[1]), bc = split(e12, c[1], c[2]), ca = split(e20, c[2], c[0]);
      fine.push_back({c[0], ab, ca});
      fine.push_back({ab, c[1], bc});
      fine.push_back({ca, bc, c[2]});
      fine.push_back({ab, bc, ca});
      if (last) continue;
      // The half of coarse edge e at its end x.
      auto half = [&](uint32_t e, uint32_t x) { return 2 * e + (x == edge_lo[e] ? 0u : 1u); };
      const auto inner = static_cast<uint32_t>(2 * edges + 3 * t);
      const uint32_t i_a = inner, i_b = inner + 1, i_c = inner + 2;  // ab-ca, ab-bc, bc-ca
      fine_lo[i_a] = std::min(ab, ca);
      fine_lo[i_b] = std::min(ab, bc);
      fine_lo[i_c] = std::min(bc, ca);
      uint32_t* te = &fine_tri_edge[12 * t];
      te[0] = half(e01, c[0]), te[1] = i_a, te[2] = half(e20, c[0]);
      te[3] = half(e01, c[1]), te[4] = half(e12, c[1]), te[5] = i_b;
      te[6] = i_c, te[7] = half(e12, c[2]), te[8] = half(e20, c[2]);
      te[9] = i_b, te[10] = i_c, te[11] = i_a;
    }
    edge_lo.swap(fine_lo);
    edge_slot.swap(fine_slot);
    tri_edge.swap(fine_tri_edge);
    m.faces.push_back(std::move(fine));
    m.level_end.push_back(static_cast<uint32_t>(m.parents.size()));
  }
  zero_positions(m, positions);
  return m;
}

}  // namespace

SemiRegularMesh subdivide(const BaseTopology& base, int levels, Positions positions) {
  if (simple_triangles(base.triangles, base.vertices)) return subdivide_simple(base, levels, positions);
  SemiRegularMesh m = level_zero(base, levels);
  std::unordered_map<uint64_t, int32_t> slots(base.curve_edges.begin(), base.curve_edges.end());
  for (int level = 1; level <= levels; ++level) {
    const std::vector<Triangle>& coarse = m.faces.back();
    EdgeMap<uint32_t> mid;
    mid.reserve(coarse.size() * 2);
    std::unordered_map<uint64_t, int32_t> next_slots;
    auto split = [&](uint32_t a, uint32_t b) {
      auto [it, fresh] = mid.emplace(edge_key(a, b), static_cast<uint32_t>(m.parents.size()));
      if (!fresh) return it->second;
      const uint32_t v = it->second;
      m.parents.push_back({std::min(a, b), std::max(a, b)});
      m.corner.push_back(0);
      auto s = slots.find(it->first);
      if (s != slots.end()) {
        m.curve.push_back(s->second);
        next_slots[edge_key(a, v)] = s->second;
        next_slots[edge_key(b, v)] = s->second;
      } else {
        m.curve.push_back(-1);
      }
      return v;
    };
    std::vector<Triangle> fine;
    fine.reserve(coarse.size() * 4);
    for (const Triangle& t : coarse) {
      const uint32_t ab = split(t[0], t[1]), bc = split(t[1], t[2]), ca = split(t[2], t[0]);
      fine.push_back({t[0], ab, ca});
      fine.push_back({ab, t[1], bc});
      fine.push_back({ca, bc, t[2]});
      fine.push_back({ab, bc, ca});
    }
    slots.swap(next_slots);
    m.faces.push_back(std::move(fine));
    m.level_end.push_back(static_cast<uint32_t>(m.parents.size()));
  }
  zero_positions(m, positions);
  return m;
}

bool canonical_mesh(const SemiRegularMesh& mesh, const BaseTopology& base, const std::vector<uint32_t>& old_of_base,
                    SemiRegularMesh& out, std::string* why) {
  auto fail = [&](const char* reason) {
    if (why) *why = reason;
    return false;
  };
  if (!mesh.hierarchy.empty()) return fail("adaptive meshes have no uniform subdivision");
  const int levels = static_cast<int>(mesh.level_end.size()) - 1;
  if (levels < 0 || old_of_base.size() != base.vertices || mesh.level_end[0] != base.vertices) return fail("base vertex counts differ");
  out = subdivide(base, levels);
  if (out.level_end != mesh.level_end) return fail("level sizes differ");
  EdgeMap<uint32_t> by_parents;
  by_parents.reserve(mesh.positions.size());
  for (uint32_t v = mesh.level_end[0]; v < mesh.positions.size(); ++v) by_parents.emplace(edge_key(mesh.parents[v][0], mesh.parents[v][1]), v);
  std::vector<uint32_t> old_of(out.parents.size());
  for (uint32_t v = 0; v < base.vertices; ++v) {
    if (old_of_base[v] >= base.vertices) return fail("bad base permutation");
    old_of[v] = old_of_base[v];
  }
  for (uint32_t v = base.vertices; v < old_of.size(); ++v) {
    auto it = by_parents.find(edge_key(old_of[out.parents[v][0]], old_of[out.parents[v][1]]));
    if (it == by_parents.end()) return fail("a vertex of the subdivision is missing");
    old_of[v] = it->second;
  }
  for (uint32_t v = 0; v < old_of.size(); ++v) {
    out.positions[v] = mesh.positions[old_of[v]];
    out.param[v] = mesh.param[old_of[v]];
    if ((out.curve[v] >= 0) != (mesh.curve[old_of[v]] >= 0)) return fail("boundary vertices differ");
  }
  return true;
}

}  // namespace ooc::codec
