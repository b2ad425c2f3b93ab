#include "codec/patch_surface.h"

#include <algorithm>
#include <cmath>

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
  ring_first_.assign(nt + 1, 0);
  ring_.reserve(12 * nt);
  for (size_t t = 0; t < nt; ++t) {
    const size_t begin = ring_.size();
    for (uint32_t corner : triangles_[t])
      for (uint32_t u : fans_.around(corner))
        if (u != t && std::find(ring_.begin() + static_cast<std::ptrdiff_t>(begin), ring_.end(), u) == ring_.end()) ring_.push_back(u);
    ring_first_[t + 1] = static_cast<uint32_t>(ring_.size());
  }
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

FootPoint PatchSurface::project(const Vec3d& p, uint32_t start) const { return project(p, start, start); }

FootPoint PatchSurface::project(const Vec3d& p, uint32_t start, uint32_t other_start) const {
  FootPoint best;
  if (triangles_.empty()) return best;
  auto eval = [&](uint32_t t) {
    const Triangle& tri = triangles_[t];
    const Vec3d q = closest_point_on_triangle(p, Vec3d(positions_[tri[0]]), Vec3d(positions_[tri[1]]), Vec3d(positions_[tri[2]]));
    return std::make_pair(q, squared_length(p - q));
  };
  start = std::min<uint32_t>(start, triangle_count() - 1);
  other_start = std::min<uint32_t>(other_start, triangle_count() - 1);
  auto [q0, d0] = eval(start);
  best = {start, q0, d0};
  // Triangles already measured: the fans of a triangle's corners overlap, and a triangle measured
  // once cannot beat the best later (the best only gets nearer), so each is measured once.
  uint32_t seen[128];
  size_t seen_count = 0;
  seen[seen_count++] = start;
  if (other_start != start) {
    auto [q1, d1] = eval(other_start);
    if (d1 < best.distance2) best = {other_start, q1, d1};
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
  for (int step = 0; step < 256; ++step) {
    const uint32_t cur = best.triangle;
    const Triangle& tri = triangles_[cur];
    const Vec3d a(positions_[tri[0]]), b(positions_[tri[1]]), c(positions_[tri[2]]);
    const Vec3d n = cross(b - a, c - a);
    const double n2 = squared_length(n);
    if (n2 > 0) {
      // Barycentric coordinates of the foot point: all clearly positive means the interior.
      const Vec3d& q = best.point;
      const double u = dot(cross(c - b, q - b), n) / n2, v = dot(cross(a - c, q - c), n) / n2;
      const double w = 1 - u - v;
      if (u > 1e-9 && v > 1e-9 && w > 1e-9) break;
    }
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
      auto [q, d] = eval(t);
      if (d < best.distance2) {
        best = {t, q, d};
        reach = std::sqrt(best.distance2 * (1 + 1e-9));
        improved = true;
      }
    }
    if (!improved) break;
  }
  return best;
}

}  // namespace ooc::codec
