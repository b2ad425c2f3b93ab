#include "codec/patch_surface.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "ooc/error.h"

namespace ooc::codec {

PatchSurface::PatchSurface(std::vector<Vec3f> positions, std::vector<Triangle> triangles)
    : positions_(std::move(positions)), triangles_(std::move(triangles)) {
  const size_t nv = positions_.size(), nt = triangles_.size();
  mass_.assign(nv, 0.0);
  for (const Triangle& t : triangles_) {
    const Vec3d a(positions_[t[0]]), b(positions_[t[1]]), c(positions_[t[2]]);
    const double area = 0.5 * length(cross(b - a, c - a));
    area_ += area;
    for (uint32_t v : t) mass_[v] += area / 3.0;
  }
  fans_ = VertexTriangles(triangles_, nv);
  // Vertex neighbours through edges, and boundary vertices (an edge with one triangle).
  boundary_.assign(nv, 0);
  vv_first_.assign(nv + 1, 0);
  std::vector<uint32_t> around;
  vv_.reserve(3 * nt);  // twice the edges, about 6 per vertex
  vv_length_.reserve(3 * nt);
  for (uint32_t v = 0; v < nv; ++v) {
    around.clear();
    for (uint32_t t_index : fans_.around(v)) {
      const Triangle& t = triangles_[t_index];
      for (int k = 0; k < 3; ++k)
        if (t[k] == v) {
          around.push_back(t[(k + 1) % 3]);
          around.push_back(t[(k + 2) % 3]);
        }
    }
    std::sort(around.begin(), around.end());
    // An edge used once around v is a boundary edge.
    for (size_t i = 0; i < around.size();) {
      size_t j = i;
      while (j < around.size() && around[j] == around[i]) ++j;
      if (j - i == 1) boundary_[v] = 1;
      vv_.push_back(around[i]);
      vv_length_.push_back(length(Vec3d(positions_[around[i]]) - Vec3d(positions_[v])));
      i = j;
    }
    vv_first_[v + 1] = static_cast<uint32_t>(vv_.size());
  }
  sphere_.resize(nt);
  for (size_t t = 0; t < nt; ++t) {
    const Vec3d a(positions_[triangles_[t][0]]), b(positions_[triangles_[t][1]]), c(positions_[triangles_[t][2]]);
    const Vec3f centre((a + b + c) / 3.0);
    const Vec3d at(centre);
    // Inflated a little, so that rounding never makes the bound exceed a true distance.
    const double radius = std::max({length(a - at), length(b - at), length(c - at)}) * (1 + 1e-9);
    sphere_[t] = {centre.x, centre.y, centre.z, std::nextafter(static_cast<float>(radius), INFINITY)};
  }
  prepared_.resize(nt);
  for (size_t t = 0; t < nt; ++t) {
    const Vec3d a(positions_[triangles_[t][0]]), b(positions_[triangles_[t][1]]), c(positions_[triangles_[t][2]]);
    const Vec3d ab = b - a, ac = c - a, n = cross(ab, ac);
    const double ab2 = dot(ab, ab), ac2 = dot(ac, ac), bc2 = squared_length(c - b), nn = dot(n, n);
    Prepared& pt = prepared_[t];
    pt.a = Vec3f(a);
    pt.ab = Vec3f(ab);
    pt.ac = Vec3f(ac);
    pt.ab2 = static_cast<float>(ab2);
    pt.ac2 = static_cast<float>(ac2);
    pt.ab_ac = static_cast<float>(dot(ab, ac));
    // closest_point_on_triangle's sliver bound (kSliverSine2), and edges whose squares stay normal floats.
    const bool usable = nn > kSliverSine2 * ab2 * ac2 && std::min({ab2, ac2, bc2}) > 1e-30;
    pt.unit_normal = usable ? Vec3f(n / std::sqrt(nn)) : Vec3f{};
    pt.is_degenerate = usable ? 0 : 1;
  }
  if (const char* salt = std::getenv("OOC_REMESH_JITTER")) {
    char* end = nullptr;
    errno = 0;
    jitter_salt_ = std::strtoull(salt, &end, 10);
    if (*salt < '0' || *salt > '9' || end == salt || *end != '\0' || errno == ERANGE)
      fail(ErrorKind::invalid_argument, std::string("OOC_REMESH_JITTER must be a salt, a non-negative integer (0: off), not '") + salt + "'");
  }
  ring_first_.assign(nt + 1, 0);
  ring_.reserve(12 * nt);
  std::vector<uint32_t> listed_for(nt, UINT32_MAX);  // the triangle whose ring lists u so far
  for (size_t t = 0; t < nt; ++t) {
    const auto self = static_cast<uint32_t>(t);
    listed_for[t] = self;
    for (uint32_t corner : triangles_[t])
      for (uint32_t u : fans_.around(corner))
        if (listed_for[u] != self) {
          listed_for[u] = self;
          ring_.push_back(u);
        }
    ring_first_[t + 1] = static_cast<uint32_t>(ring_.size());
  }
  vertex_normal_.assign(nv, Vec3d{});
  for (const Triangle& t : triangles_) {
    const Vec3d a(positions_[t[0]]);
    const Vec3d n = cross(Vec3d(positions_[t[1]]) - a, Vec3d(positions_[t[2]]) - a);  // area-weighted
    for (uint32_t v : t) vertex_normal_[v] += n;
  }
  for (Vec3d& n : vertex_normal_) n = normalized(n);
  // Curvature: the umbrella offset relative to the local edge length.
  curvature_.assign(nv, 0.0);
  for (uint32_t v = 0; v < nv; ++v) {
    const uint32_t b = vv_first_[v], e = vv_first_[v + 1];
    if (e == b || boundary_[v]) continue;
    Vec3d avg{};
    double len = 0;
    for (uint32_t i = b; i < e; ++i) {
      avg += Vec3d(positions_[vv_[i]]);
      len += vv_length_[i];
    }
    avg = avg / double(e - b);
    len /= double(e - b);
    if (len > 0) curvature_[v] = length(avg - Vec3d(positions_[v])) / len;
  }
}

// Inlined into the walks, which call them some 4 times per projection: the call and the returned
// record cost as much as a third of the test.
[[gnu::always_inline]] inline PatchSurface::Closest PatchSurface::closest_on(uint32_t t, const Vec3d& p) const {
  Closest c = closest_prepared(t, p);
  if (jitter_salt_) jitter(t, p, c);
  return c;
}

[[gnu::always_inline]] inline PatchSurface::Closest PatchSurface::closest_prepared(uint32_t t, const Vec3d& p) const {
  const Prepared& pt = prepared_[t];
  const Vec3d a(pt.a);
  if (pt.degenerate()) {
    const Triangle& tri = triangles_[t];
    const Vec3d q = closest_point_on_triangle(p, Vec3d(positions_[tri[0]]), Vec3d(positions_[tri[1]]), Vec3d(positions_[tri[2]]));
    return {q, squared_length(p - q), false};
  }
  // Ericson's Voronoi regions with the edges' dot products read, not computed: bp = ap - ab and
  // cp = ap - ac, so dot(ab, bp) = d1 - |ab|^2 and so on. The corners come exactly from the positions.
  const Vec3d ab(pt.ab), ac(pt.ac);
  const double ab2 = pt.ab2, ac2 = pt.ac2, ab_ac = pt.ab_ac;
  const Vec3d ap = p - a;
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  auto at = [&](const Vec3d& q) { return Closest{q, squared_length(p - q), false}; };
  if (d1 <= 0 && d2 <= 0) return at(a);
  const double d3 = d1 - ab2, d4 = d2 - ab_ac;
  if (d3 >= 0 && d4 <= d3) return at(Vec3d(positions_[triangles_[t][1]]));
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return at(a + ab * (d1 / ab2));
  const double d5 = d1 - ab_ac, d6 = d2 - ac2;
  if (d6 >= 0 && d5 <= d6) return at(Vec3d(positions_[triangles_[t][2]]));
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return at(a + ac * (d2 / ac2));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) return at(a + ab + (ac - ab) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))));
  // The face region: projected on the plane (see closest_point_on_triangle for why not barycentric).
  const Vec3d n(pt.unit_normal);
  const double h = dot(ap, n);
  return {p - n * h, h * h, true};
}

void PatchSurface::jitter(uint32_t t, const Vec3d& p, Closest& c) const {
  // SplitMix64 of the salt, the triangle and the query's bits.
  auto mix = [](uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
  };
  uint64_t bits[3];
  std::memcpy(bits, &p, sizeof bits);
  const uint64_t h = mix(mix(mix(mix(jitter_salt_) ^ t) ^ bits[0]) ^ bits[1] ^ (bits[2] << 1));
  const Prepared& pt = prepared_[t];
  const double scale = 1e-10 * std::sqrt(std::max(pt.ab2, pt.ac2));
  const Vec3d offset{double(h & 0xFFFFF) / 0x80000 - 1, double((h >> 20) & 0xFFFFF) / 0x80000 - 1, double((h >> 40) & 0xFFFFF) / 0x80000 - 1};
  c.point += offset * scale;
  c.distance2 = squared_length(p - c.point);
}

bool PatchSurface::line_crossing(uint32_t t, const Vec3d& origin, const Vec3d& direction, Vec3d& point) const {
  const Prepared& pt = prepared_[t];
  if (pt.degenerate()) return false;
  const Vec3d a(pt.a), n(pt.unit_normal);
  const double along = dot(direction, n);
  // Parallel within rounding: no single crossing.
  if (!(std::abs(along) > 1e-12 * length(direction))) return false;
  const Vec3d q = origin + direction * (dot(a - origin, n) / along);
  // Barycentric coordinates (u, w) of q on a + u ab + w ac, from the Gram matrix the walk uses.
  const Vec3d ab(pt.ab), ac(pt.ac), aq = q - a;
  const double ab2 = pt.ab2, ac2 = pt.ac2, ab_ac = pt.ab_ac;
  const double det = ab2 * ac2 - ab_ac * ab_ac;
  if (!(det > 0)) return false;
  const double d1 = dot(ab, aq), d2 = dot(ac, aq);
  const double u = (ac2 * d1 - ab_ac * d2) / det, w = (ab2 * d2 - ab_ac * d1) / det;
  if (!(u >= 0 && w >= 0 && u + w <= 1)) return false;
  point = q;
  return true;
}

const TriangleBvh& PatchSurface::tree() const {
  std::call_once(tree_once_, [&] {
    TriangleMesh mesh;
    mesh.positions = positions_;
    mesh.triangles = triangles_;
    tree_ = std::make_unique<TriangleBvh>(mesh);
  });
  return *tree_;
}

FootPoint PatchSurface::project(const Vec3d& p, uint32_t start) const { return project(p, start, start); }

FootPoint PatchSurface::project(const Vec3d& p, uint32_t start, uint32_t other_start) const {
  FootPoint best;
  if (triangles_.empty()) return best;
  start = std::min<uint32_t>(start, triangle_count() - 1);
  other_start = std::min<uint32_t>(other_start, triangle_count() - 1);
  Closest c0 = closest_on(start, p);
  best = {start, c0.point, c0.distance2};
  bool interior = c0.interior;
  // Triangles already measured: the fans of a triangle's corners overlap, and a triangle measured
  // once cannot beat the best later (the best only gets nearer), so each is measured once.
  uint32_t seen[128];
  size_t seen_count = 0;
  seen[seen_count++] = start;
  if (other_start != start) {
    const Closest c1 = closest_on(other_start, p);
    if (c1.distance2 < best.distance2) {
      best = {other_start, c1.point, c1.distance2};
      interior = c1.interior;
    }
    seen[seen_count++] = other_start;
  }
  auto first_visit = [&](uint32_t t) {
    for (size_t i = 0; i < seen_count; ++i)
      if (seen[i] == t) return false;
    if (seen_count < 128) seen[seen_count++] = t;
    return true;
  };
  // Descend through the triangles around the current best triangle's corners. A closest point inside
  // a triangle (not on its border) is a local minimum of the distance: stop there.
  for (int step = 0; step < 256 && !interior; ++step) {
    const uint32_t cur = best.triangle;
    bool improved = false;
    // No point of a triangle is nearer than its sphere: skip it when that is clearly no nearer than the
    // best (the margin keeps ties within rounding to the exact test). Skipped triangles need not be
    // remembered: the best only gets nearer, so they stay skipped.
    double reach = std::sqrt(best.distance2 * (1 + 1e-9));
    for (uint32_t i = ring_first_[cur]; i < ring_first_[cur + 1]; ++i) {
      const uint32_t t = ring_[i];
      const Sphere& sphere = sphere_[t];
      const double bound = sphere.radius + reach;
      if (squared_length(p - Vec3d{sphere.x, sphere.y, sphere.z}) > bound * bound || !first_visit(t)) continue;
      const Closest c = closest_on(t, p);
      if (c.distance2 < best.distance2) {
        best = {t, c.point, c.distance2};
        interior = c.interior;
        reach = std::sqrt(best.distance2 * (1 + 1e-9));
        improved = true;
      }
    }
    if (!improved) break;
  }
  return best;
}

}  // namespace ooc::codec
