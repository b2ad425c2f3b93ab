#include "codec/wavelet.h"

#include <algorithm>
#include <cmath>
#include <map>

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
    const uint32_t begin = fan_begin[v], end = fan_begin[v + 1], size = end - begin;
    auto next_of = [&](uint32_t x) {
      uint32_t found = UINT32_MAX;
      for (uint32_t i = begin; i < end; ++i)
        if (fan[i].first == x) found = fan[i].second;  // the last, as a map keyed by `next` would keep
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
};

}  // namespace

ButterflyWavelet::ButterflyWavelet(const SemiRegularMesh& mesh, double update_weight) : mesh_(mesh) {
  const int levels = static_cast<int>(mesh.level_end.size()) - 1;
  levels_.resize(static_cast<size_t>(std::max(0, levels)));
  for (int k = 1; k <= levels; ++k) {
    Level& L = levels_[static_cast<size_t>(k - 1)];
    const std::vector<Triangle>& tris = mesh.hierarchy.empty() ? mesh.faces[static_cast<size_t>(k - 1)] : mesh.hierarchy[static_cast<size_t>(k - 1)];
    const uint32_t coarse_n = mesh.level_end[static_cast<size_t>(k - 1)];
    const uint32_t fine_n = mesh.level_end[static_cast<size_t>(k)];
    const Coarse cm(tris, coarse_n);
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
          for (uint32_t n : cm.boundary_nbrs[a])
            if (n != b && mesh.curve[n] >= 0) prev = n;
        if (!curve_end(b, c))
          for (uint32_t n : cm.boundary_nbrs[b])
            if (n != a && mesh.curve[n] >= 0) next = n;
        if (prev != UINT32_MAX && next != UINT32_MAX) {
          for (uint32_t t : {a, b, prev, next}) term(t);
          o.weights = rule(kCurve4, {9.0 / 16, 9.0 / 16, -1.0 / 16, -1.0 / 16});
        } else if (prev != UINT32_MAX || next != UINT32_MAX) {
          // Terms in the order of their roles (the parent inside the curve, the end, the one beyond),
          // which both patches of a seam agree on whatever their vertex numbering.
          if (prev != UINT32_MAX)
            for (uint32_t t : {a, b, prev}) term(t);
          else
            for (uint32_t t : {b, a, next}) term(t);
          o.weights = rule(kCurve3, {3.0 / 4, 3.0 / 8, -1.0 / 8});
        } else {
          for (uint32_t t : {a, b}) term(t);
          o.weights = rule(kMidpoint, {0.5, 0.5});
        }
      } else {
        const uint32_t cv = cm.opposite(a, b), dv = cm.opposite(b, a);
        o.c = cv == UINT32_MAX ? -1 : static_cast<int32_t>(cv);
        o.d = dv == UINT32_MAX ? -1 : static_cast<int32_t>(dv);
        const bool both = cv != UINT32_MAX && dv != UINT32_MAX;
        const uint32_t va = cm.valence(a), vb = cm.valence(b);
        const bool interior = !cm.boundary(a) && !cm.boundary(b);
        bool done = false;
        if (both && interior && va == 6 && vb == 6) {
          // The wings: the apexes of the triangles across the four outer edges of (a, b, c) and (b, a, d).
          const uint32_t w1 = cm.opposite(cv, b), w2 = cm.opposite(a, cv), w3 = cm.opposite(dv, a), w4 = cm.opposite(b, dv);
          if (w1 != UINT32_MAX && w2 != UINT32_MAX && w3 != UINT32_MAX && w4 != UINT32_MAX) {
            for (uint32_t t : {a, b, cv, dv, w1, w2, w3, w4}) term(t);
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
              for (uint32_t r : rings[s]) term(r);
              if (!added) continue;
              L.weights.push_back(0.75 * share);
              for (double w : zorin_weights(static_cast<int>(rings[s].size()))) L.weights.push_back(w * share);
            }
            o.weights = it->second;
            done = true;
          }
        }
        if (!done && both) {
          for (uint32_t t : {a, b, cv, dv}) term(t);
          o.weights = rule(kBoundary, {3.0 / 8, 3.0 / 8, 1.0 / 8, 1.0 / 8});
          done = true;
        }
        if (!done) {
          for (uint32_t t : {a, b}) term(t);
          o.weights = rule(kMidpoint, {0.5, 0.5});
        }
      }
      o.count = static_cast<uint32_t>(L.term_vertex.size()) - o.first;
      L.odd.push_back(o);
    }
    // Update: interior coarse vertices from all their new neighbours, curve vertices from their two
    // curve neighbours, curve ends not at all.
    if (update_weight != 0) {
      // (coarse vertex, odd index) pairs, sorted: each vertex's new neighbours in level order (a counting
      // sort by coarse vertex; odd indices come in ascending order).
      auto updates = [&](const Odd& o, uint32_t e) { return mesh.curve[e] < 0 || (o.curve && mesh.curve[o.vertex] == mesh.curve[e]); };
      std::vector<uint32_t> first(size_t{coarse_n} + 1, 0);
      for (const Odd& o : L.odd)
        for (uint32_t e : {o.a, o.b})
          if (updates(o, e)) ++first[e + 1];
      for (uint32_t e = 0; e < coarse_n; ++e) first[e + 1] += first[e];
      std::vector<std::pair<uint32_t, uint32_t>> around(first[coarse_n]);
      for (uint32_t i = 0; i < L.odd.size(); ++i) {
        const Odd& o = L.odd[i];
        for (uint32_t e : {o.a, o.b})
          if (updates(o, e)) around[first[e]++] = {e, i};
      }
      L.update_begin.push_back(0);
      for (size_t i = 0; i < around.size();) {
        const uint32_t e = around[i].first;
        size_t j = i;
        while (j < around.size() && around[j].first == e) ++j;
        const size_t count = j - i;
        if (!(mesh.curve[e] >= 0 && (mesh.corner[e] || count != 2))) {  // curve ends are not updated
          L.update_vertex.push_back(e);
          L.update_weight.push_back(update_weight / static_cast<double>(count));
          for (size_t m = i; m < j; ++m) L.update_odd.push_back(around[m].second);
          L.update_begin.push_back(static_cast<uint32_t>(L.update_odd.size()));
        }
        i = j;
      }
    }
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
  std::vector<Vec3d> x(mesh_.level_end[static_cast<size_t>(level)]);
  std::copy(c.base.begin(), c.base.end(), x.begin());
  std::vector<Vec3d> world;
  for (int k = 1; k <= level; ++k) {
    const Level& L = levels_[static_cast<size_t>(k - 1)];
    const std::vector<Vec3d>* d = static_cast<size_t>(k - 1) < c.details.size() ? &c.details[static_cast<size_t>(k - 1)] : nullptr;
    const bool have = d && d->size() == L.odd.size();
    world.assign(L.odd.size(), Vec3d{});
    if (have)
      for (size_t i = 0; i < L.odd.size(); ++i) {
        const auto f = frame(L.odd[i], x);
        const Vec3d& q = (*d)[i];
        world[i] = f[0] * q.x + f[1] * q.y + f[2] * q.z;
      }
    apply_update(L, world, x, -1.0);
    for (size_t i = 0; i < L.odd.size(); ++i) {
      const Odd& o = L.odd[i];
      x[o.vertex] = predict(L, o, x) + world[i];
    }
  }
  return x;
}

}  // namespace ooc::codec
