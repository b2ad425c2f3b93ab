// The patch surface's closest-point walk (codec/patch_surface.h): its prepared triangles give the same
// points as the exact test of ooc/surface_distance.h, and the walk from a nearby start finds the
// global closest point of a smooth surface.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <random>
#include <string>

#include "codec/patch_surface.h"
#include "ooc/error.h"
#include "ooc/surface_distance.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

// From a start next to the answer, the walk on a sphere lands on the tree's closest point: the same
// distance and point within a millionth of an edge (the prepared triangles' edges and normals are
// floats, which is far below the float positions' own rounding). The queries lie within an edge of
// the surface.
TEST(PatchSurface, TheWalkFindsTheClosestPointOfASmoothSurface) {
  const TriangleMesh mesh = icosphere(5);
  const codec::PatchSurface surface(mesh.positions, mesh.triangles);
  const TriangleBvh tree(mesh);
  const double edge = std::sqrt(4 * surface.area() / std::sqrt(3.0) / double(mesh.triangles.size()));
  std::mt19937 rng(7);
  std::uniform_int_distribution<uint32_t> pick(0, static_cast<uint32_t>(mesh.triangles.size() - 1));
  std::uniform_real_distribution<double> offset(-0.5 * edge, 0.5 * edge);
  for (int trial = 0; trial < 2000; ++trial) {
    const Triangle& t = mesh.triangles[pick(rng)];
    const Vec3d centre = (Vec3d(mesh.positions[t[0]]) + Vec3d(mesh.positions[t[1]]) + Vec3d(mesh.positions[t[2]])) / 3.0;
    // Outside, where the distance over a convex surface has one local minimum (inside, the planes of two
    // faces across a convex edge each hold one).
    Vec3d p = centre + Vec3d{offset(rng), offset(rng), offset(rng)};
    if (length(p) < 1) p = p * (2 / length(p) - 1);
    const ClosestHit exact = tree.closest(p);
    // A start one vertex fan away from the answer.
    const uint32_t start = surface.some_triangle(mesh.triangles[exact.triangle][trial % 3]);
    const codec::FootPoint walk = surface.project(p, start);
    ASSERT_NEAR(std::sqrt(walk.distance2), std::sqrt(exact.distance2), 1e-6 * edge) << "trial " << trial << " walk " << walk.triangle << " exact " << exact.triangle << " start " << start << " p " << p.x << " " << p.y << " " << p.z << " d " << std::sqrt(walk.distance2) << " " << std::sqrt(exact.distance2) << " edge " << edge;
    ASSERT_LE(length(walk.point - exact.point), 1e-6 * edge) << "trial " << trial;
    ASSERT_NEAR(std::sqrt(walk.distance2), length(walk.point - p), 1e-6 * edge);
  }
}

// Zero-area triangles (three collinear corners, two equal corners) and slivers go to the general test:
// the walk over a strip of them still returns the nearest point of the strip, measured exactly.
TEST(PatchSurface, DegenerateTrianglesAreMeasuredExactly) {
  TriangleMesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 1e-9f, 0}, {2, 1, 0}};
  m.triangles = {{0, 1, 2},   // collinear: no area
                 {0, 1, 3},   // a proper triangle
                 {0, 3, 4},   // another
                 {1, 1, 3},   // a repeated corner
                 {1, 5, 2},   // a sliver
                 {1, 6, 3}};  // a proper one beside it
  const codec::PatchSurface surface(m.positions, m.triangles);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> coordinate(-0.5, 2.5);
  for (int trial = 0; trial < 500; ++trial) {
    const Vec3d p{coordinate(rng), coordinate(rng), coordinate(rng) - 1.0};
    double best = INFINITY;
    for (const Triangle& t : m.triangles)
      best = std::min(best, squared_length(p - closest_point_on_triangle(p, Vec3d(m.positions[t[0]]), Vec3d(m.positions[t[1]]),
                                                                          Vec3d(m.positions[t[2]]))));
    for (uint32_t start = 0; start < m.triangles.size(); ++start) {
      const codec::FootPoint walk = surface.project(p, start);
      ASSERT_TRUE(std::isfinite(walk.distance2));
      // A walk may stop at a local minimum only where the strip bends; this one is flat.
      EXPECT_NEAR(walk.distance2, best, 1e-12) << "trial " << trial << " start " << start;
    }
  }
}

// A line crosses a triangle where it meets its plane inside it: the point lies on the line and on the
// triangle's plane, and its projection onto the surface is itself; a line that meets the plane outside
// the triangle, runs parallel to it, or meets a zero-area triangle gives no crossing.
TEST(PatchSurface, ALineCrossesATriangleWhereItMeetsItsPlaneInsideIt) {
  TriangleMesh m;
  m.positions = {{0, 0, 0}, {2, 0, 0}, {0, 2, 1}, {3, 0, 0}, {4, 0, 0}};
  m.triangles = {{0, 1, 2}, {1, 3, 4}};  // a tilted triangle; a zero-area one
  const codec::PatchSurface surface(m.positions, m.triangles);
  const Vec3d a(m.positions[0]), b(m.positions[1]), c(m.positions[2]);
  const Vec3d normal = normalized(cross(b - a, c - a));
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(0, 1), spread(-1, 1);
  int inside = 0, outside = 0;
  for (int trial = 0; trial < 1000; ++trial) {
    double u = unit(rng), w = unit(rng);
    const bool in = u + w < 0.98 && u > 0.01 && w > 0.01;
    const bool out = u + w > 1.02;
    if (!in && !out) continue;
    const Vec3d target = a + (b - a) * u + (c - a) * w;
    const Vec3d direction = normalized(Vec3d{spread(rng), spread(rng), spread(rng)} + normal * 1.5);
    const Vec3d origin = target - direction * (2 * unit(rng) - 1);
    Vec3d point;
    const bool crossed = surface.line_crossing(0, origin, direction, point);
    ASSERT_EQ(crossed, in) << "trial " << trial << " u " << u << " w " << w;
    if (!crossed) {
      ++outside;
      continue;
    }
    ++inside;
    EXPECT_LE(length(point - target), 1e-6) << "trial " << trial;
    EXPECT_LE(length(cross(point - origin, direction)), 1e-6) << "on the line, trial " << trial;
    EXPECT_LE(std::abs(dot(point - a, normal)), 1e-6) << "on the plane, trial " << trial;
    EXPECT_LE(std::sqrt(surface.project(point, 0).distance2), 1e-6) << "on the surface, trial " << trial;
  }
  EXPECT_GT(inside, 100);
  EXPECT_GT(outside, 100);
  Vec3d point;
  const Vec3d along = normalized(b - a);
  EXPECT_FALSE(surface.line_crossing(0, a + normal * 0.1, along, point)) << "parallel to the plane";
  EXPECT_FALSE(surface.line_crossing(1, Vec3d{3.5, -1, 0}, Vec3d{0, 1, 0}, point)) << "zero-area triangle";
}

// OOC_REMESH_JITTER (a measuring aid) moves the walk's points by about 1e-10 of an edge, the same way
// for the same query, and not at all when unset.
TEST(PatchSurface, TheJitterMovesFootPointsByAboutATenBillionthOfAnEdge) {
  const TriangleMesh mesh = icosphere(3);
  ASSERT_EQ(unsetenv("OOC_REMESH_JITTER"), 0);
  const codec::PatchSurface plain(mesh.positions, mesh.triangles);
  ASSERT_EQ(setenv("OOC_REMESH_JITTER", "3", 1), 0);
  const codec::PatchSurface jittered(mesh.positions, mesh.triangles);
  ASSERT_EQ(unsetenv("OOC_REMESH_JITTER"), 0);
  const double edge = std::sqrt(4 * plain.area() / std::sqrt(3.0) / double(mesh.triangles.size()));
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> coordinate(-1.2, 1.2);
  int moved = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3d p{coordinate(rng), coordinate(rng), coordinate(rng)};
    const codec::FootPoint a = plain.project(p, 0), b = jittered.project(p, 0), c = jittered.project(p, 0);
    EXPECT_EQ(b.point, c.point) << "trial " << trial;
    if (a.triangle == b.triangle) {
      EXPECT_LE(length(a.point - b.point), 1e-9 * edge) << "trial " << trial;
      moved += a.point != b.point;
    }
  }
  EXPECT_GT(moved, 150);
}

// A salt that is not a plain non-negative integer is refused by name, not read as 0 (off): a draw that
// silently did not draw would look like the unperturbed remesh.
TEST(PatchSurface, ABadJitterSaltIsRefusedByName) {
  const TriangleMesh mesh = icosphere(1);
  for (const char* bad : {"x", "3x", "-1", "", " 3", "99999999999999999999999"}) {
    ASSERT_EQ(setenv("OOC_REMESH_JITTER", bad, 1), 0);
    try {
      const codec::PatchSurface surface(mesh.positions, mesh.triangles);
      ADD_FAILURE() << "salt '" << bad << "' accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("OOC_REMESH_JITTER"), std::string::npos) << e.what();
    }
  }
  ASSERT_EQ(setenv("OOC_REMESH_JITTER", "0", 1), 0);
  EXPECT_NO_THROW(codec::PatchSurface(mesh.positions, mesh.triangles));
  ASSERT_EQ(unsetenv("OOC_REMESH_JITTER"), 0);
}

}  // namespace
}  // namespace ooc::test
