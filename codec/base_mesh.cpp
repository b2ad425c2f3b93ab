#include "codec/base_mesh.h"

#include <algorithm>
#include <map>
#include <set>

namespace ooc::codec {

namespace {

using Edge = std::pair<uint32_t, uint32_t>;
Edge undirected(uint32_t a, uint32_t b) { return {std::min(a, b), std::max(a, b)}; }

// The rotation of a triangle that starts at its smallest vertex (orientation kept).
Triangle canonical(Triangle t) {
  while (t[0] > t[1] || t[0] > t[2]) t = {t[1], t[2], t[0]};
  return t;
}

struct Checker {
  std::vector<Triangle>& tris;
  uint32_t seeds;
  std::set<uint32_t> bad;
  std::string problem;

  void blame(const std::string& what, std::initializer_list<uint32_t> regions) {
    if (problem.empty()) problem = what;
    for (uint32_t r : regions) bad.insert(r);
  }

  // Directed edge counts of the current triangles.
  std::map<Edge, std::pair<int, int>> edge_uses() const {  // undirected edge -> (uses lo->hi, uses hi->lo)
    std::map<Edge, std::pair<int, int>> m;
    for (const Triangle& t : tris)
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = t[k], b = t[(k + 1) % 3];
        auto& u = m[undirected(a, b)];
        (a < b ? u.first : u.second)++;
      }
    return m;
  }
};

// Fills small holes (loops of at most 6 open edges) with triangles: where four or more regions meet
// at one input vertex, no input triangle sees three of them and the dual has a hole there.
void fill_small_holes(const PatchSurface& surface, const std::vector<Vec3d>& centre, Checker& c,
                      const std::set<Edge>& expected_boundary) {
  const auto uses = c.edge_uses();
  // Open edges, reversed: the hole's boundary as a loop of directed edges.
  std::map<uint32_t, std::vector<uint32_t>> next;
  for (const auto& [e, u] : uses) {
    if (u.first + u.second != 1 || expected_boundary.count(e)) continue;
    if (u.first == 1) next[e.second].push_back(e.first);  // triangle has lo->hi: the hole runs hi->lo
    else next[e.first].push_back(e.second);
  }
  std::set<uint32_t> visited;
  for (const auto& [start, outs] : next) {
    if (visited.count(start) || outs.size() != 1) continue;
    std::vector<uint32_t> loop{start};
    uint32_t cur = start;
    bool simple = true;
    while (true) {
      auto it = next.find(cur);
      if (it == next.end() || it->second.size() != 1) {
        simple = false;
        break;
      }
      cur = it->second[0];
      if (cur == start) break;
      if (std::find(loop.begin(), loop.end(), cur) != loop.end() || loop.size() > 6) {
        simple = false;
        break;
      }
      loop.push_back(cur);
    }
    for (uint32_t v : loop) visited.insert(v);
    if (!simple || loop.size() < 3 || loop.size() > 6) continue;
    // Ear clipping, always cutting the shortest diagonal.
    while (loop.size() > 3) {
      size_t best = 0;
      double best_len = 1e300;
      for (size_t i = 0; i < loop.size(); ++i) {
        const uint32_t a = loop[(i + loop.size() - 1) % loop.size()], b = loop[(i + 1) % loop.size()];
        const double len = squared_length(centre[a] - centre[b]);
        if (len < best_len) {
          best_len = len;
          best = i;
        }
      }
      const uint32_t a = loop[(best + loop.size() - 1) % loop.size()], b = loop[best], d = loop[(best + 1) % loop.size()];
      c.tris.push_back(canonical({a, b, d}));
      loop.erase(loop.begin() + static_cast<std::ptrdiff_t>(best));
    }
    c.tris.push_back(canonical({loop[0], loop[1], loop[2]}));
  }
  (void)surface;
}

// The vertex between the two edges of `t` that lie on one boundary curve, or -1 (not an ear).
int64_t ear_tip(const Triangle& t, const std::map<Edge, int>& curve_of) {
  int curve[3];
  for (int k = 0; k < 3; ++k) {
    const auto it = curve_of.find(undirected(t[k], t[(k + 1) % 3]));
    curve[k] = it == curve_of.end() ? -1 : it->second;
  }
  for (int k = 0; k < 3; ++k)  // edges k and k+1 meet at t[k+1]
    if (curve[k] >= 0 && curve[k] == curve[(k + 1) % 3]) return t[(k + 1) % 3];
  return -1;
}

}  // namespace

// An ear (a, b, c) with tip b and inner edge c-a becomes (a, b, d), (b, c, d), d the far vertex of the
// triangle (a, c, d) across it, where both new triangles keep the orientation of the quad (a, b, c, d)
// at the given positions. b then reaches into the patch; the diagonal is kept where the flip would fold.
uint32_t flip_ears(const std::vector<Vec3d>& p, const std::map<Edge, int>& curve_of, std::vector<Triangle>& tris) {
  std::map<Edge, std::vector<uint32_t>> by_directed_edge;  // (from, to) -> triangles
  auto index = [&](uint32_t t, bool add) {
    for (int k = 0; k < 3; ++k) {
      auto& list = by_directed_edge[{tris[t][k], tris[t][(k + 1) % 3]}];
      if (add) list.push_back(t);
      else list.erase(std::remove(list.begin(), list.end(), t), list.end());
    }
  };
  for (uint32_t t = 0; t < tris.size(); ++t) index(t, true);
  auto has_edge = [&](uint32_t a, uint32_t b) {
    const auto ab = by_directed_edge.find({a, b}), ba = by_directed_edge.find({b, a});
    return (ab != by_directed_edge.end() && !ab->second.empty()) || (ba != by_directed_edge.end() && !ba->second.empty());
  };
  uint32_t flips = 0;
  // Every flip removes an ear, so this ends; a pass can enable flips an earlier one skipped.
  for (int pass = 0; pass < 4; ++pass) {
    bool changed = false;
    for (uint32_t t = 0; t < tris.size(); ++t) {
      const int64_t tip = ear_tip(tris[t], curve_of);
      if (tip < 0) continue;
      Triangle e = tris[t];
      while (e[1] != tip) e = {e[1], e[2], e[0]};
      const uint32_t a = e[0], b = e[1], c = e[2];
      const auto across = by_directed_edge.find({a, c});
      if (across == by_directed_edge.end() || across->second.size() != 1) continue;
      const uint32_t u = across->second[0];
      Triangle f = tris[u];
      while (f[0] != a) f = {f[1], f[2], f[0]};
      const uint32_t d = f[2];
      if (d == b || has_edge(b, d)) continue;
      const Vec3d quad = cross(p[b] - p[a], p[c] - p[a]) + cross(p[c] - p[a], p[d] - p[a]);
      if (dot(cross(p[b] - p[a], p[d] - p[a]), quad) <= 0 || dot(cross(p[c] - p[b], p[d] - p[b]), quad) <= 0) continue;
      // Only flips that leave fewer ears (a loop of four samples has two ears whichever its diagonal).
      const Triangle abd{a, b, d}, bcd{b, c, d};
      if ((ear_tip(abd, curve_of) >= 0) + (ear_tip(bcd, curve_of) >= 0) >= 1 + (ear_tip(f, curve_of) >= 0)) continue;
      index(t, false);
      index(u, false);
      tris[t] = canonical({a, b, d});
      tris[u] = canonical({b, c, d});
      index(t, true);
      index(u, true);
      ++flips;
      changed = true;
    }
    if (!changed) break;
  }
  return flips;
}

DualMesh build_dual(const PatchSurface& surface, const std::vector<uint32_t>& label, const std::vector<Vec3d>& seed_positions,
                    const std::vector<std::pair<uint32_t, uint32_t>>& boundary_edges, const std::vector<int>& boundary_curves,
                    int64_t euler) {
  DualMesh out;
  const auto seeds = static_cast<uint32_t>(seed_positions.size());
  // Region centres (for choosing diagonals when filling holes): mean of the region's vertices.
  std::vector<Vec3d> centre(seeds);
  std::vector<double> count(seeds, 0);
  for (uint32_t v = 0; v < surface.vertex_count(); ++v)
    if (label[v] < seeds) {
      centre[label[v]] += surface.position(v);
      count[label[v]] += 1;
    }
  for (uint32_t s = 0; s < seeds; ++s)
    if (count[s] > 0) centre[s] = centre[s] / count[s];

  // A triangle wherever three regions meet (with the first input triangle where they do).
  std::set<Triangle> seen;
  std::map<Triangle, uint32_t> witness;
  const auto& input = surface.triangles();
  for (uint32_t i = 0; i < input.size(); ++i) {
    const Triangle& t = input[i];
    const uint32_t a = label[t[0]], b = label[t[1]], c = label[t[2]];
    if (a == b || b == c || a == c || a >= seeds || b >= seeds || c >= seeds) continue;
    if (seen.insert(canonical({a, b, c})).second) witness.emplace(canonical({a, b, c}), i);
  }
  Checker c{out.triangles, seeds, {}, {}};
  out.triangles.assign(seen.begin(), seen.end());
  // The same three regions in both orientations: the regions fold over each other.
  for (const Triangle& t : out.triangles)
    if (seen.count(canonical({t[0], t[2], t[1]}))) c.blame("a triangle in both orientations", {t[0], t[1], t[2]});

  std::set<Edge> expected;
  for (const auto& [a, b] : boundary_edges) expected.insert(undirected(a, b));
  if (c.problem.empty()) fill_small_holes(surface, centre, c, expected);
  // Ears (base_mesh.h): flipped where the quad allows it, counted where they stay.
  std::map<Edge, int> curve_of;
  for (size_t i = 0; i < boundary_edges.size() && i < boundary_curves.size(); ++i)
    curve_of[undirected(boundary_edges[i].first, boundary_edges[i].second)] = boundary_curves[i];
  if (c.problem.empty()) out.ears_flipped = flip_ears(seed_positions, curve_of, out.triangles);
  for (const Triangle& t : out.triangles) out.ears += ear_tip(t, curve_of) >= 0;

  // Edges: at most two triangles, in opposite directions; the expected boundary exactly once.
  const auto uses = c.edge_uses();
  for (const auto& [e, u] : uses) {
    const int total = u.first + u.second;
    if (total > 2) c.blame("an edge with more than two triangles", {e.first, e.second});
    else if (u.first > 1 || u.second > 1) c.blame("two triangles with the same edge direction", {e.first, e.second});
    else if (total == 1 && !expected.count(e)) c.blame("a hole in the dual", {e.first, e.second});
  }
  for (const Edge& e : expected) {
    auto it = uses.find(e);
    if (it == uses.end() || it->second.first + it->second.second != 1) c.blame("a boundary edge missing", {e.first, e.second});
  }
  // Every seed: used, and its triangles one fan.
  std::vector<std::vector<uint32_t>> around(seeds);
  for (uint32_t t = 0; t < out.triangles.size(); ++t)
    for (uint32_t v : out.triangles[t]) around[v].push_back(t);
  for (uint32_t s = 0; s < seeds; ++s) {
    if (around[s].empty()) {
      c.blame("a region without a triangle", {s});
      continue;
    }
    // Fan connectivity through edges at s.
    std::vector<uint32_t> comp(around[s].size());
    for (size_t i = 0; i < comp.size(); ++i) comp[i] = static_cast<uint32_t>(i);
    auto find = [&](uint32_t x) {
      while (comp[x] != x) x = comp[x] = comp[comp[x]];
      return x;
    };
    std::map<uint32_t, uint32_t> by_other;  // neighbour vertex -> first triangle (position in around)
    for (size_t i = 0; i < around[s].size(); ++i) {
      const Triangle& t = out.triangles[around[s][i]];
      for (uint32_t o : t) {
        if (o == s) continue;
        auto [it, fresh] = by_other.emplace(o, static_cast<uint32_t>(i));
        if (!fresh) {
          const uint32_t x = find(it->second), y = find(static_cast<uint32_t>(i));
          if (x != y) comp[std::max(x, y)] = std::min(x, y);
        }
      }
    }
    size_t fans = 0;
    for (size_t i = 0; i < comp.size(); ++i) fans += find(static_cast<uint32_t>(i)) == i;
    if (fans != 1) c.blame("a region whose triangles are not one fan", {s});
  }
  // Topology: V - E + F as the patch's.
  if (c.problem.empty()) {
    const int64_t chi = int64_t(seeds) - int64_t(uses.size()) + int64_t(out.triangles.size());
    if (chi != euler) {
      c.blame("the base mesh has another topology than the patch (Euler characteristic " + std::to_string(chi) +
                  " instead of " + std::to_string(euler) + ")",
              {});
    }
  }
  out.problem = c.problem;
  out.bad_regions.assign(c.bad.begin(), c.bad.end());
  return out;
}

}  // namespace ooc::codec
