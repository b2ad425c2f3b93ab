// The original surface of one patch, as the remesher sees it: vertices with their masses (a third of
// the area of the incident triangles), normals and a curvature estimate, edge adjacency, the boundary chains,
// and closest-point projection onto the surface by a local walk from a starting triangle.
//
// Contracts: built once per patch, then read-only (thread-compatible). Zero-area triangles are kept
// (they carry no mass). project() returns the closest point on the triangles it explores: the walk
// descends across edges and vertex fans from the start triangle, so it finds the global closest point
// when the start is near it (which is how the remesher calls it: from a parent's foot point).
//
// A measuring aid, off unless asked for: with the environment variable OOC_REMESH_JITTER set to a
// positive integer (a salt; 0 is off, anything but digits is refused with an error), every closest point the walk measures moves by a pseudo-random 1e-10 of
// its triangle's edges, a function of the salt, the triangle and the query (so the result stays
// deterministic for each salt), which also changes the walk's choices between near ties. A remesh then draws again what rounding decides; bench/bench_remesh_draws.sh
// measures how far the remesh's PSNR spreads over such draws (thin parts make it spread by dBs).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "ooc/geometry.h"
#include "ooc/surface_distance.h"
#include "ooc/vertex_triangles.h"

namespace ooc::codec {

struct FootPoint {
  uint32_t triangle = 0;
  Vec3d point;
  double distance2 = 0;
};

class PatchSurface {
 public:
  PatchSurface(std::vector<Vec3f> positions, std::vector<Triangle> triangles);

  uint32_t vertex_count() const { return static_cast<uint32_t>(positions_.size()); }
  uint32_t triangle_count() const { return static_cast<uint32_t>(triangles_.size()); }
  const std::vector<Vec3f>& positions() const { return positions_; }
  const std::vector<Triangle>& triangles() const { return triangles_; }
  Vec3d position(uint32_t v) const { return Vec3d(positions_[v]); }
  double mass(uint32_t v) const { return mass_[v]; }
  double area() const { return area_; }
  // |mean curvature| estimate times a typical edge length (dimensionless, 0 on flat parts).
  double curvature(uint32_t v) const { return curvature_[v]; }
  // The unit normal at a vertex: its triangles' normals weighted by their areas (zero where they cancel).
  const Vec3d& vertex_normal(uint32_t v) const { return vertex_normal_[v]; }

  // Neighbours of a vertex (by edges) with the edge lengths, as rows.
  uint32_t neighbour_begin(uint32_t v) const { return vv_first_[v]; }
  uint32_t neighbour_end(uint32_t v) const { return vv_first_[v + 1]; }
  uint32_t neighbour(uint32_t i) const { return vv_[i]; }
  double edge_length(uint32_t i) const { return vv_length_[i]; }
  // Triangles around a vertex, as rows.
  uint32_t fan_begin(uint32_t v) const { return fans_.first[v]; }
  uint32_t fan_end(uint32_t v) const { return fans_.first[v + 1]; }
  uint32_t fan(uint32_t i) const { return fans_.list[i]; }
  bool on_boundary(uint32_t v) const { return boundary_[v] != 0; }

  // The closest point of the surface to p, searched from `start` (a triangle index).
  FootPoint project(const Vec3d& p, uint32_t start) const;
  // The same from the nearer of two starts (both measured first): for a point between two points
  // whose feet are known, the walk then rarely leaves them.
  FootPoint project(const Vec3d& p, uint32_t start, uint32_t other_start) const;
  // Where the line through `origin` along `direction` crosses triangle t: true, with the point, when it
  // crosses its plane inside the triangle (borders included); false for a line parallel to its plane or
  // a degenerate triangle. A point found is on the surface (to the rounding of project()'s face region).
  bool line_crossing(uint32_t t, const Vec3d& origin, const Vec3d& direction, Vec3d& point) const;
  // The exact closest point over the whole patch: a tree over its triangles, built on the first call
  // (thread-safe) and shared by everything that measures against the patch's input.
  const TriangleBvh& tree() const;
  // A triangle incident to vertex v (a start for project()).
  uint32_t some_triangle(uint32_t v) const { return fans_.first[v] < fans_.first[v + 1] ? fans_.list[fans_.first[v]] : 0; }

 private:
  std::vector<Vec3f> positions_;
  std::vector<Triangle> triangles_;
  std::vector<double> mass_, curvature_;
  std::vector<Vec3d> vertex_normal_;
  std::vector<uint32_t> vv_first_, vv_;
  std::vector<double> vv_length_;
  VertexTriangles fans_;
  std::vector<uint8_t> boundary_;
  // Per triangle a bounding sphere (centroid, radius): project() skips triangles it proves farther
  // than the best so far without computing their closest point.
  // In floats (16 bytes, half the cache lines of doubles), the radius measured from the rounded centre
  // and rounded up: still a bound, so the walk skips only triangles that doubles would skip too.
  struct Sphere {
    float x, y, z, radius;
  };
  std::vector<Sphere> sphere_;
  // Per triangle what its closest-point test needs, read from one cache line: a corner, the two edges
  // from it, their dot products and the unit normal (Ericson's six dot products become two, and the
  // face region's projection one more). A triangle with a zero edge or a sliver's area has
  // `degenerate` set and goes to the general closest_point_on_triangle.
  struct alignas(64) Prepared {
    Vec3f a, ab, ac, unit_normal;
    float ab2, ac2, ab_ac;
    uint32_t is_degenerate;
    bool degenerate() const { return is_degenerate != 0; }
  };
  static_assert(sizeof(Prepared) == 64);
  std::vector<Prepared> prepared_;
  // The closest point of triangle t to p, its squared distance, and whether it lies in the face's
  // interior region (a local minimum of the distance over the surface: the walk stops there).
  struct Closest {
    Vec3d point;
    double distance2;
    bool interior;
  };
  Closest closest_on(uint32_t t, const Vec3d& p) const;  // closest_prepared, jittered when asked
  Closest closest_prepared(uint32_t t, const Vec3d& p) const;
  // Per triangle, the other triangles around its corners, each once, in the order the corners' fans
  // meet them (corner 0's fan, then the new ones of corner 1's, then of corner 2's): project()'s steps.
  std::vector<uint32_t> ring_first_, ring_;
  double area_ = 0;
  mutable std::once_flag tree_once_;
  mutable std::unique_ptr<TriangleBvh> tree_;
  uint64_t jitter_salt_ = 0;  // OOC_REMESH_JITTER; 0: none
  void jitter(uint32_t t, const Vec3d& p, Closest& c) const;
};

}  // namespace ooc::codec
