// Surface distance: exact closest points, the BVH against brute force, sampling, the distances on shapes
// whose answer is known, determinism, and ooc-compare's exit codes.
#include <tbb/global_control.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <random>
#include <utility>

#include "ooc/error.h"
#include "ooc/surface_distance.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

// An nx x ny grid over [0, 1]^2 at height z, two triangles per cell.
TriangleMesh grid(int nx, int ny, float z) {
  TriangleMesh m;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) m.positions.push_back({static_cast<float>(i) / nx, static_cast<float>(j) / ny, z});
  auto id = [&](int i, int j) { return static_cast<uint32_t>(j * (nx + 1) + i); };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      m.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

Vec3d corner(const TriangleMesh& m, uint32_t t, int k) { return Vec3d(m.positions[m.triangles[t][k]]); }

ClosestHit brute_force(const TriangleMesh& m, const Vec3d& p) {
  ClosestHit best;
  for (uint32_t t = 0; t < m.triangles.size(); ++t) {
    const Vec3d q = closest_point_on_triangle(p, corner(m, t, 0), corner(m, t, 1), corner(m, t, 2));
    const double d2 = squared_length(p - q);
    if (d2 < best.distance2) best = {q, d2, t};
  }
  return best;
}

// A soup of random triangles of random sizes, with zero-area ones among them (collinear, two corners
// equal, all three equal).
TriangleMesh random_soup(int count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1), size(0.001f, 0.2f);
  TriangleMesh m;
  for (int i = 0; i < count; ++i) {
    const Vec3f c{u(rng), u(rng), u(rng)};
    const float s = size(rng);
    const Vec3f a = c + Vec3f{u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f} * s;
    Vec3f b = c + Vec3f{u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f} * s;
    Vec3f d = c + Vec3f{u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f} * s;
    switch (i % 17) {
      case 3: d = a + (b - a) * 2.0f; break;  // collinear, d beyond b
      case 5: b = a; break;
      case 7: b = a, d = a; break;
      case 11: d = a + (b - a) * 0.5f; break;  // collinear, d between
      default: break;
    }
    const auto base = static_cast<uint32_t>(m.positions.size());
    m.positions.insert(m.positions.end(), {a, b, d});
    m.triangles.push_back({base, base + 1, base + 2});
  }
  return m;
}

TEST(SurfaceDistance, ClosestPointOnSegment) {
  const Vec3d a{0, 0, 0}, b{2, 0, 0};
  EXPECT_EQ(closest_point_on_segment({1, 1, 0}, a, b), Vec3d(1, 0, 0));
  EXPECT_EQ(closest_point_on_segment({-1, 1, 0}, a, b), a);
  EXPECT_EQ(closest_point_on_segment({3, 0, 5}, a, b), b);
  EXPECT_EQ(closest_point_on_segment({3, 0, 5}, a, a), a);  // a point
}

TEST(SurfaceDistance, ClosestPointOnTriangleRegions) {
  const Vec3d a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};
  EXPECT_EQ(closest_point_on_triangle({-1, -1, 1}, a, b, c), a);
  EXPECT_EQ(closest_point_on_triangle({2, -0.5, 0}, a, b, c), b);
  EXPECT_EQ(closest_point_on_triangle({-0.2, 3, -1}, a, b, c), c);
  EXPECT_EQ(closest_point_on_triangle({0.5, -1, 0}, a, b, c), Vec3d(0.5, 0, 0));   // edge ab
  EXPECT_EQ(closest_point_on_triangle({-1, 0.25, 2}, a, b, c), Vec3d(0, 0.25, 0)); // edge ac
  const Vec3d on_bc = closest_point_on_triangle({1, 1, 0}, a, b, c);               // edge bc
  EXPECT_NEAR(on_bc.x, 0.5, 1e-15);
  EXPECT_NEAR(on_bc.y, 0.5, 1e-15);
  EXPECT_EQ(closest_point_on_triangle({0.25, 0.25, -3}, a, b, c), Vec3d(0.25, 0.25, 0));  // face
  // Far above a tiny tilted triangle: the distance keeps its digits (Ericson's barycentric form
  // would divide by a sum that cancels here).
  const Vec3d ta{0.3, 0.1, 0.2}, tb = ta + Vec3d{1e-6, 2e-7, -1e-7}, tc = ta + Vec3d{-2e-7, 1e-6, 3e-7};
  const Vec3d inside = ta + (tb - ta) * 0.3 + (tc - ta) * 0.2;
  const Vec3d up = normalized(cross(tb - ta, tc - ta));
  for (double height : {1e-3, 1.0, 1e3}) {
    const Vec3d q = closest_point_on_triangle(inside + up * height, ta, tb, tc);
    EXPECT_NEAR(length(inside + up * height - q), height, 1e-14 * height + 1e-15);
    EXPECT_NEAR(length(q - inside), 0, 1e-15 * height + 1e-15);
  }
}

TEST(SurfaceDistance, ClosestPointOnTriangleIsOptimal) {
  // Against a dense barycentric grid of each triangle: the answer lies on the triangle and no grid
  // point is nearer (beyond the rounding of the grid points themselves).
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  constexpr int kGrid = 60;
  for (int trial = 0; trial < 300; ++trial) {
    const Vec3d a{u(rng), u(rng), u(rng)}, b{u(rng), u(rng), u(rng)}, c{u(rng), u(rng), u(rng)};
    const Vec3d p{2 * u(rng), 2 * u(rng), 2 * u(rng)};
    const Vec3d q = closest_point_on_triangle(p, a, b, c);
    const double d = length(p - q);
    // q on the triangle: barycentric coordinates in [0, 1] up to rounding.
    const Vec3d n = cross(b - a, c - a);
    const double area2 = dot(n, n);
    const double wb = dot(cross(q - a, c - a), n) / area2, wc = dot(cross(b - a, q - a), n) / area2;
    EXPECT_GE(wb, -1e-9);
    EXPECT_GE(wc, -1e-9);
    EXPECT_LE(wb + wc, 1 + 1e-9);
    EXPECT_NEAR(std::abs(dot(q - a, n)) / std::sqrt(area2), 0, 1e-12);
    double grid_min = HUGE_VAL;
    for (int i = 0; i <= kGrid; ++i)
      for (int j = 0; i + j <= kGrid; ++j) {
        const Vec3d g = a + (b - a) * (double(i) / kGrid) + (c - a) * (double(j) / kGrid);
        grid_min = std::min(grid_min, length(p - g));
      }
    EXPECT_LE(d, grid_min + 1e-12) << "trial " << trial;
    // And the grid, with spacing h, comes within h of any point of the triangle.
    const double h = std::max({length(b - a), length(c - a), length(c - b)}) / kGrid;
    EXPECT_GE(d, grid_min - h) << "trial " << trial;
  }
}

TEST(SurfaceDistance, ZeroAreaTrianglesAreSearchedAsEdges) {
  const Vec3d a{0, 0, 0}, b{1, 0, 0}, mid{0.5, 0, 0}, far{3, 0, 0};
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-2, 4);
  for (int trial = 0; trial < 500; ++trial) {
    const Vec3d p{u(rng), u(rng) - 1, u(rng) - 1};
    // Collinear with the third corner between and beyond, two corners equal, all equal.
    const double seg_ab = length(p - closest_point_on_segment(p, a, b));
    const double seg_af = length(p - closest_point_on_segment(p, a, far));
    EXPECT_NEAR(length(p - closest_point_on_triangle(p, a, b, mid)), seg_ab, 1e-12);
    EXPECT_NEAR(length(p - closest_point_on_triangle(p, a, mid, b)), seg_ab, 1e-12);
    EXPECT_NEAR(length(p - closest_point_on_triangle(p, a, b, far)), seg_af, 1e-12);
    EXPECT_NEAR(length(p - closest_point_on_triangle(p, far, a, b)), seg_af, 1e-12);
    EXPECT_NEAR(length(p - closest_point_on_triangle(p, a, a, b)), seg_ab, 1e-12);
    EXPECT_NEAR(length(p - closest_point_on_triangle(p, a, b, b)), seg_ab, 1e-12);
    EXPECT_NEAR(length(p - closest_point_on_triangle(p, b, a, a)), seg_ab, 1e-12);
    EXPECT_EQ(closest_point_on_triangle(p, b, b, b), b);
  }
  // Collinear along a general direction: the corners are off the line by roundings, so the region
  // tests see signs at random and some points reach the face formula, whose plane is then noise.
  std::uniform_real_distribution<double> t(-1, 1);
  int checked = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Vec3d o{t(rng), t(rng), t(rng)}, dir = normalized(Vec3d{t(rng), t(rng), t(rng)});
    const double s0 = t(rng), s1 = t(rng), s2 = t(rng);
    const Vec3d pa = o + dir * s0, pb = o + dir * s1, pc = o + dir * s2;
    const Vec3d p{2 * t(rng), 2 * t(rng), 2 * t(rng)};
    const double lo = std::min({s0, s1, s2}), hi = std::max({s0, s1, s2});
    const double want = length(p - closest_point_on_segment(p, o + dir * lo, o + dir * hi));
    ASSERT_NEAR(length(p - closest_point_on_triangle(p, pa, pb, pc)), want, 1e-9) << trial;
    ++checked;
  }
  EXPECT_EQ(checked, 2000);
}

TEST(SurfaceDistance, BvhMatchesBruteForce) {
  const TriangleMesh m = random_soup(3000, 11);
  const TriangleBvh bvh(m);
  EXPECT_EQ(bvh.triangle_count(), m.triangles.size());
  EXPECT_GT(bvh.depth(), 5);
  EXPECT_LE(bvh.depth(), 80);
  EXPECT_GT(bvh.node_count(), m.triangles.size() / 4);
  Box3 box;
  for (const Vec3f& q : m.positions) box.add(q);
  EXPECT_EQ(bvh.bounds().lo, box.lo);
  EXPECT_EQ(bvh.bounds().hi, box.hi);

  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-0.5, 1.5);
  std::uniform_int_distribution<uint32_t> any(0, static_cast<uint32_t>(m.triangles.size() - 1));
  uint32_t previous = kNoTriangle;
  for (int i = 0; i < 3000; ++i) {
    // Points in and around the soup, and some on it (where ties and zero distances happen).
    Vec3d p{u(rng), u(rng), u(rng)};
    if (i % 5 == 0) p = corner(m, any(rng), i % 3);
    if (i % 7 == 0) p = p * 20.0;
    const ClosestHit want = brute_force(m, p);
    const ClosestHit got = bvh.closest(p);
    ASSERT_NE(got.triangle, kNoTriangle);
    EXPECT_NEAR(got.distance2, want.distance2, 1e-12) << i;
    EXPECT_EQ(got.distance2, want.distance2) << i;  // the same routine on the same triangles
    EXPECT_EQ(got.distance2, squared_length(p - got.point));
    // The triangle it names does give that distance.
    const Vec3d q = closest_point_on_triangle(p, corner(m, got.triangle, 0), corner(m, got.triangle, 1),
                                              corner(m, got.triangle, 2));
    EXPECT_EQ(squared_length(p - q), got.distance2);
    // A hint, good or bad, changes nothing but the work.
    EXPECT_EQ(bvh.closest(p, any(rng)).distance2, want.distance2);
    EXPECT_EQ(bvh.closest(p, previous).distance2, want.distance2);
    EXPECT_EQ(bvh.closest(p, 0xfffffff0u).distance2, want.distance2);  // out of range: ignored
    previous = got.triangle;
  }
}

TEST(SurfaceDistance, BvhBuiltInParallelMatchesBruteForce) {
  // Large enough for the builder to split subtrees across threads and splice them.
  const TriangleMesh m = random_soup(40000, 13);
  const TriangleBvh bvh(m);
  std::mt19937 rng(14);
  std::uniform_real_distribution<double> u(-0.2, 1.2);
  for (int i = 0; i < 150; ++i) {
    const Vec3d p{u(rng), u(rng), u(rng)};
    EXPECT_EQ(bvh.closest(p).distance2, brute_force(m, p).distance2) << i;
  }
  // The same tree whatever the thread count.
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  const TriangleBvh serial(m);
  EXPECT_EQ(serial.node_count(), bvh.node_count());
  EXPECT_EQ(serial.depth(), bvh.depth());
  for (int i = 0; i < 1000; ++i) {
    const Vec3d p{u(rng), u(rng), u(rng)};
    const ClosestHit x = bvh.closest(p), y = serial.closest(p);
    EXPECT_EQ(x.triangle, y.triangle);
    EXPECT_EQ(x.distance2, y.distance2);
  }
}

// Blocks (consecutive triangles taken as one subdivision hierarchy) change the tree, never an answer:
// on a soup, where the blocks are not compact at all, and on a 1:4 subdivided grid, where they are.
TEST(SurfaceDistance, BvhOverBlocksMatchesBruteForce) {
  TriangleMesh grid;
  {
    // Two levels of 1:4 subdivision of a strip of 30 triangles, in subdivision order (the four
    // children of a triangle together).
    std::vector<Vec3f> p;
    std::vector<Triangle> tris;
    for (uint32_t i = 0; i < 31; ++i) {
      p.push_back({float(i), 0, 0.1f * float(i % 3)});
      p.push_back({float(i) + 0.5f, 1, 0});
    }
    for (uint32_t i = 0; i < 30; ++i) tris.push_back(i % 2 ? Triangle{i, i + 2, i + 1} : Triangle{i, i + 1, i + 2});
    for (int level = 0; level < 2; ++level) {
      std::vector<Triangle> fine;
      for (const Triangle& t : tris) {
        uint32_t m[3];
        for (int k = 0; k < 3; ++k) {
          const Vec3f a = p[t[k]], b = p[t[(k + 1) % 3]];
          m[k] = static_cast<uint32_t>(p.size());
          p.push_back({(a.x + b.x) / 2, (a.y + b.y) / 2, (a.z + b.z) / 2 + 0.01f});
        }
        fine.insert(fine.end(), {{t[0], m[0], m[2]}, {m[0], t[1], m[1]}, {m[2], m[1], t[2]}, {m[0], m[1], m[2]}});
      }
      tris = std::move(fine);
    }
    grid.positions = p;
    grid.triangles = tris;
  }
  const TriangleMesh soup = random_soup(4096, 21);
  std::mt19937 rng(22);
  std::uniform_real_distribution<double> u(-0.5, 1.5);
  const std::vector<std::pair<const TriangleMesh*, uint32_t>> cases{{&grid, 16}, {&grid, 4}, {&soup, 16}, {&soup, 4096}};
  for (const auto& [m, block] : cases) {
    const TriangleBvh blocks(*m, block), plain(*m);
    EXPECT_EQ(blocks.triangle_count(), m->triangles.size());
    EXPECT_EQ(blocks.bounds().lo, plain.bounds().lo);
    EXPECT_EQ(blocks.bounds().hi, plain.bounds().hi);
    const double scale = m == &grid ? 31.0 : 1.0;
    for (int i = 0; i < 500; ++i) {
      const Vec3d p{u(rng) * scale, u(rng), u(rng)};
      const ClosestHit got = blocks.closest(p, i % 2 ? kNoTriangle : static_cast<uint32_t>(i % m->triangles.size()));
      EXPECT_EQ(got.distance2, brute_force(*m, p).distance2) << "block " << block << " query " << i;
      const Vec3d q = closest_point_on_triangle(p, corner(*m, got.triangle, 0), corner(*m, got.triangle, 1), corner(*m, got.triangle, 2));
      EXPECT_EQ(squared_length(p - q), got.distance2);
    }
  }
  EXPECT_THROW(TriangleBvh(soup, 3), Error);  // 4096 triangles are not blocks of 3
  EXPECT_THROW(TriangleBvh(soup, 0), Error);
}

TEST(SurfaceDistance, BvhOnDegenerateLayouts) {
  // Every centroid equal (no split plane separates anything), then sizes in geometric progression
  // (a heuristic that peels one triangle per level): the tree stays shallow and exact.
  TriangleMesh same;
  for (uint32_t i = 0; i < 1000; ++i) {
    const float s = 1.0f + static_cast<float>(i) * 0.001f;
    same.positions.insert(same.positions.end(), {{-s, 0, 0}, {s, 0, 0}, {0, 0, 0}});
    same.triangles.push_back({3 * i, 3 * i + 1, 3 * i + 2});
  }
  TriangleMesh progression;
  for (uint32_t i = 0; i < 2000; ++i) {
    const float x = std::ldexp(1.0f, -static_cast<int>(i % 120)), w = x * 0.1f;
    progression.positions.insert(progression.positions.end(), {{x, 0, 0}, {x + w, 0, 0}, {x, w, static_cast<float>(i)}});
    progression.triangles.push_back({3 * i, 3 * i + 1, 3 * i + 2});
  }
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1, 2);
  for (const TriangleMesh* m : {&same, &progression}) {
    const TriangleBvh bvh(*m);
    EXPECT_LE(bvh.depth(), 80);
    for (int i = 0; i < 300; ++i) {
      const Vec3d p{u(rng), u(rng), u(rng) * 1000};
      EXPECT_EQ(bvh.closest(p).distance2, brute_force(*m, p).distance2);
    }
  }
}

TEST(SurfaceDistance, BvhEdgeCasesAndBadInput) {
  const TriangleBvh empty(TriangleMesh{});
  EXPECT_EQ(empty.closest({1, 2, 3}).triangle, kNoTriangle);
  EXPECT_TRUE(std::isinf(empty.closest({1, 2, 3}).distance2));
  EXPECT_TRUE(empty.bounds().empty());

  TriangleMesh one;
  one.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  one.triangles = {{0, 1, 2}};
  const TriangleBvh single(one);
  EXPECT_EQ(single.depth(), 1);
  EXPECT_EQ(single.closest({0.2, 0.2, 2}).distance2, 4.0);
  EXPECT_EQ(single.closest({0.2, 0.2, 2}).triangle, 0u);

  TriangleMesh bad = one;
  bad.triangles.push_back({0, 1, 3});
  EXPECT_THROW(TriangleBvh{bad}, Error);
  bad = one;
  bad.positions[1].y = std::nanf("");
  EXPECT_THROW(TriangleBvh{bad}, Error);
}

TEST(SurfaceDistance, AreaAndBounds) {
  const TriangleMesh g = grid(4, 5, 2.0f);
  EXPECT_NEAR(surface_area(g), 1.0, 1e-12);
  TriangleMesh with_stray = g;
  with_stray.positions.push_back({100, 100, 100});  // unreferenced: not part of the surface
  const Box3 b = surface_bounds(with_stray);
  EXPECT_EQ(b.lo, Vec3d(0, 0, 2));
  EXPECT_EQ(b.hi, Vec3d(1, 1, 2));
}

TEST(SurfaceDistance, SamplingPlanAndSamples) {
  const TriangleMesh g = grid(10, 10, 0.0f);  // 121 vertices, 200 triangles, 320 edges
  const SampleCounts c = plan_samples(g, 10000);
  EXPECT_EQ(c.vertices, 121u);  // all: fewer than 5% of the budget
  EXPECT_EQ(c.edges, 1500u);
  EXPECT_EQ(c.faces, 10000u - 1500u - 121u);
  EXPECT_EQ(c.total(), 10000u);
  const SampleCounts few = plan_samples(g, 1000);  // 5%: 50 of the 121 vertices
  EXPECT_EQ(few.vertices, 50u);
  EXPECT_EQ(few.total(), 1000u);
  EXPECT_EQ(plan_samples(g, 1).faces, 1u);

  const std::vector<SurfaceSample> s = sample_surface(g, 10000, 7);
  ASSERT_EQ(s.size(), 10000u);
  std::vector<uint64_t> per_triangle(g.triangles.size()), per_vertex(g.positions.size());
  double weight = 0;
  uint64_t faces = 0, edges = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    const SurfaceSample& x = s[i];
    switch (x.kind) {
      case SampleKind::face: {
        ++faces;
        weight += x.weight;
        ++per_triangle[x.element];
        const Vec3d q = closest_point_on_triangle(x.position, corner(g, x.element, 0), corner(g, x.element, 1),
                                                  corner(g, x.element, 2));
        EXPECT_LE(length(q - x.position), 1e-15);
        break;
      }
      case SampleKind::edge:
        ++edges;
        EXPECT_EQ(x.weight, 0.0);
        EXPECT_EQ(x.position.z, 0.0);
        // On a grid line: x or y, or x - y (the diagonals), a multiple of 1/10.
        EXPECT_TRUE(std::abs(x.position.x * 10 - std::round(x.position.x * 10)) < 1e-6 ||
                    std::abs(x.position.y * 10 - std::round(x.position.y * 10)) < 1e-6 ||
                    std::abs((x.position.x - x.position.y) * 10 - std::round((x.position.x - x.position.y) * 10)) < 1e-6)
            << x.position.x << " " << x.position.y;
        break;
      case SampleKind::vertex:
        EXPECT_EQ(x.weight, 0.0);
        EXPECT_EQ(x.position, Vec3d(g.positions[x.element]));
        ++per_vertex[x.element];
        break;
    }
    if (i > 0) {
      EXPECT_LE(static_cast<int>(s[i - 1].kind), static_cast<int>(x.kind));
    }
  }
  EXPECT_EQ(faces, c.faces);
  EXPECT_EQ(edges, c.edges);
  EXPECT_NEAR(weight, 1.0, 1e-12);
  // Equal areas: every triangle gets the floor or the ceiling of its share; every vertex once.
  const double share = static_cast<double>(c.faces) / g.triangles.size();
  for (uint64_t k : per_triangle) {
    EXPECT_GE(k, static_cast<uint64_t>(std::floor(share)));
    EXPECT_LE(k, static_cast<uint64_t>(std::ceil(share)));
  }
  for (uint64_t k : per_vertex) EXPECT_EQ(k, 1u);

  // Area-proportional on unequal triangles: one triangle of area 3/4 of the total.
  TriangleMesh two;
  two.positions = {{0, 0, 0}, {3, 0, 0}, {0, 1, 0}, {0, 0, 5}, {1, 0, 5}, {0, 1, 5}};
  two.triangles = {{0, 1, 2}, {3, 4, 5}};
  uint64_t big = 0, small = 0;
  for (const SurfaceSample& x : sample_surface(two, 1000, 1))
    if (x.kind == SampleKind::face) (x.element == 0 ? big : small)++;
  EXPECT_EQ(big + small, plan_samples(two, 1000).faces);
  EXPECT_NEAR(static_cast<double>(big) / (big + small), 0.75, 1.0 / (big + small));
}

TEST(SurfaceDistance, FaceSamplesAreUniformInsideTriangles) {
  // One triangle: the sub-triangle at corner a scaled by 1/2 holds a quarter of the area, hence of
  // the samples; the band along edge bc where a's barycentric is below 0.1 holds 19%.
  TriangleMesh one;
  one.positions = {{0, 0, 0}, {4, 0, 0}, {1, 3, 0}};
  one.triangles = {{0, 1, 2}};
  const std::vector<SurfaceSample> s = sample_surface(one, 100000, 3);
  double near_a = 0, near_bc = 0, faces = 0;
  for (const SurfaceSample& x : s) {
    if (x.kind != SampleKind::face) continue;
    ++faces;
    // Barycentric coordinate of a: 1 at a, 0 on bc.
    const double wa = 1 - x.position.x / 4 - x.position.y * (1 - 1.0 / 4) / 3;
    if (wa > 0.5) ++near_a;
    if (wa < 0.1) ++near_bc;
  }
  // Not just within the binomial spread: the samples are stratified in bands parallel to bc (of equal
  // area), so both counts are exact to within a sample or two.
  EXPECT_NEAR(near_a, 0.25 * faces, 2);
  EXPECT_NEAR(near_bc, 0.19 * faces, 2);
}

TEST(SurfaceDistance, RampRmsAndHausdorff) {
  // The unit square at z = 0 against the plane z = x (a large square, so every foot point is inside):
  // d = x / sqrt(2), RMS^2 = integral of x^2 / 2 = 1/6, max at x = 1.
  const TriangleMesh a = grid(1, 1, 0.0f);
  TriangleMesh ramp;
  ramp.positions = {{-3, -3, -3}, {4, -3, 4}, {4, 4, 4}, {-3, 4, -3}};
  ramp.triangles = {{0, 1, 2}, {0, 2, 3}};
  CompareOptions o;
  o.samples = 200000;
  const DistanceReport r = compare_meshes(a, ramp, o);
  EXPECT_NEAR(r.rms_ab, std::sqrt(1.0 / 6), 2e-3 * std::sqrt(1.0 / 6));
  EXPECT_NEAR(r.hausdorff_ab, 1 / std::sqrt(2.0), 1e-12);  // the corners x = 1 are vertices
}

TEST(SurfaceDistance, RefusesWhatItCannotMeasure) {
  const TriangleMesh g = grid(2, 2, 0.0f);
  EXPECT_THROW(plan_samples(g, 0), Error);
  EXPECT_THROW(plan_samples(g, kMaxSamples + 1), Error);
  EXPECT_THROW(plan_samples(TriangleMesh{}, 100), Error);
  TriangleMesh flat;
  flat.positions = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.triangles = {{0, 1, 2}};
  try {
    plan_samples(flat, 100);
    ADD_FAILURE() << "zero area accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::unsupported);
    EXPECT_NE(std::string(e.what()).find("zero area"), std::string::npos) << e.what();
  }
  EXPECT_THROW(compare_meshes(g, TriangleMesh{}, {}), Error);
  CompareOptions zero;
  zero.samples = 0;
  try {
    compare_meshes(g, g, zero);
    ADD_FAILURE() << "0 samples accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::invalid_argument);
  }
}

TEST(SurfaceDistance, IdenticalMeshesAreAtZero) {
  // An axis-aligned plane: face samples land exactly on it and project onto themselves, so the RMS
  // is exactly 0 and its PSNR infinite.
  const TriangleMesh g = grid(20, 20, 0.5f);
  CompareOptions o;
  o.samples = 100000;
  const DistanceReport flat = compare_meshes(g, g, o);
  EXPECT_EQ(flat.rms_sym, 0.0);
  EXPECT_TRUE(std::isinf(flat.psnr_rms) && flat.psnr_rms > 0);
  // Edge samples may come back from another triangle's edge formula, rounded in x and y.
  EXPECT_LE(flat.hausdorff_sym, 1e-15);
  EXPECT_GT(flat.psnr_hausdorff, 300);
  // A curved surface: sample points are rounded off their triangles' planes by an ulp or so.
  const TriangleMesh s = icosphere(3, 1.0);
  const DistanceReport r = compare_meshes(s, s, o);
  EXPECT_LE(r.hausdorff_sym, 1e-15);
  EXPECT_LE(r.rms_sym, r.hausdorff_sym);
  EXPECT_GT(r.psnr_rms, 290);
}

TEST(SurfaceDistance, ParallelSquares) {
  // Every point of either square is exactly 0.01f above or below the other one (same x, y grid).
  const TriangleMesh a = grid(10, 10, 0.0f), b = grid(7, 13, 0.01f);
  CompareOptions o;
  o.samples = 100000;
  const DistanceReport r = compare_meshes(a, b, o);
  const double d = 0.01f;
  for (double v : {r.rms_ab, r.rms_ba, r.hausdorff_ab, r.hausdorff_ba, r.rms_sym, r.hausdorff_sym})
    EXPECT_NEAR(v, d, 1e-12 * d);
  EXPECT_EQ(r.samples_a, 100000u);
  EXPECT_EQ(r.samples_b, 100000u);
  EXPECT_NEAR(r.diagonal_a, std::sqrt(2.0), 1e-15);
  EXPECT_NEAR(r.psnr_rms, 20 * std::log10(std::sqrt(2.0) / d), 1e-9);
  EXPECT_NEAR(r.psnr_hausdorff, r.psnr_rms, 1e-9);
}

TEST(SurfaceDistance, SphereAgainstScaledSphere) {
  // P = icosphere, Q = 1.01 P: both convex with the same face normals. For x on P, d(x, Q) is the
  // least gap to Q's face planes, between 0.01 h_min (h: face plane distances from the centre) and
  // 0.01 h of x's face; for y on Q, d(y, P) >= 0.01 h_min and <= |y - y / 1.01| <= 0.01 r_max.
  const TriangleMesh p = icosphere(4, 1.0), q = icosphere(4, 1.01);
  double h_min = HUGE_VAL, r_max = 0;
  for (uint32_t t = 0; t < p.triangles.size(); ++t) {
    const Vec3d n = normalized(cross(corner(p, t, 1) - corner(p, t, 0), corner(p, t, 2) - corner(p, t, 0)));
    const double h = dot(n, corner(p, t, 0));
    h_min = std::min(h_min, h);
    // Convexity, which the bounds rest on: every vertex is behind every face plane (checked on a
    // subset of faces to keep this quick).
    if (t % 97 == 0) {
      for (const Vec3f& v : p.positions) ASSERT_LE(dot(n, Vec3d(v)), h + 1e-6);
    }
  }
  for (const Vec3f& v : p.positions) r_max = std::max(r_max, length(Vec3d(v)));
  const double lo = 0.01 * h_min - 3e-7, hi = 0.01 * r_max + 3e-7;  // slack: float vertex positions
  ASSERT_GT(lo, 0.0099);  // the tessellation error bound is tight enough to mean something
  CompareOptions o;
  o.samples = 200000;
  const DistanceReport r = compare_meshes(p, q, o);
  for (double v : {r.rms_ab, r.rms_ba, r.hausdorff_ab, r.hausdorff_ba}) {
    EXPECT_GE(v, lo);
    EXPECT_LE(v, hi);
  }
  EXPECT_LE(r.rms_ab, r.hausdorff_ab);
  EXPECT_LE(r.rms_ba, r.hausdorff_ba);
}

TEST(SurfaceDistance, SpikeShowsInHausdorffNotInRms) {
  const TriangleMesh flat = grid(40, 40, 0.0f);
  TriangleMesh spiky = flat;
  const uint32_t apex = 20 * 41 + 20;
  spiky.positions[apex].z = 0.5f;
  CompareOptions o;
  o.samples = 200000;  // 1681 vertices: all sampled, the apex among them
  const DistanceReport r = compare_meshes(flat, spiky, o);
  EXPECT_NEAR(r.hausdorff_ba, 0.5, 1e-12);  // the apex, 0.5 above the plane
  EXPECT_NEAR(r.hausdorff_sym, 0.5, 1e-12);
  // The plane under the spike is within half a cell of the spike's steep sides.
  EXPECT_LT(r.hausdorff_ab, 0.025);
  // RMS: the spike's faces are about 3% of the area, at heights averaging 0.5 / sqrt(6) in RMS.
  EXPECT_LT(r.rms_ba, 0.1 * r.hausdorff_ba);
  EXPECT_GT(r.rms_ba, 0.01);
  EXPECT_LT(r.rms_ab, 0.01);
  EXPECT_EQ(r.rms_sym, std::max(r.rms_ab, r.rms_ba));
}

// A local defect shows in the localization: one vertex of a fine grid raised (a bump over its six
// triangles, 0.17% of them) holds nearly all of B's squared distance, in the cell at the bump; a
// uniform offset spreads it over all triangles.
TEST(SurfaceDistance, LocalizationFindsALocalDefect) {
  const TriangleMesh flat = grid(60, 60, 0.0f);
  TriangleMesh bumped = flat;
  const uint32_t apex = 17 * 61 + 43;  // (43/60, 17/60)
  bumped.positions[apex].z = 0.02f;
  CompareOptions o;
  o.samples = 400000;
  o.regions = 3;
  const DistanceReport r = compare_meshes(flat, bumped, o);
  ASSERT_FALSE(r.where_ba.regions.empty());
  EXPECT_GT(r.where_ba.worst_1, 0.999);  // 72 triangles hold the six
  EXPECT_GT(r.where_ba.regions[0].share, 0.5);
  const Vec3d at(bumped.positions[apex]);
  EXPECT_LT(length(r.where_ba.regions[0].center - at), 2.0 / 60);
  double shares = 0;
  for (const ErrorRegion& place : r.where_ba.regions) shares += place.share;
  EXPECT_GT(shares, 0.99);  // the bump spans at most a few cells
  EXPECT_LE(r.where_ba.regions.size(), 3u);
  for (size_t i = 1; i < r.where_ba.regions.size(); ++i) EXPECT_GE(r.where_ba.regions[i - 1].share, r.where_ba.regions[i].share);

  // Uniformly off: the worst 1% of the triangles hold about 1%.
  const DistanceReport uniform = compare_meshes(flat, grid(60, 60, 0.01f), o);
  EXPECT_GT(uniform.where_ba.worst_1, 0.005);
  EXPECT_LT(uniform.where_ba.worst_1, 0.03);
  EXPECT_LT(uniform.where_ba.regions[0].share, 0.01);

  // Without regions, nothing is localized; identical meshes have nothing to localize.
  o.regions = 0;
  EXPECT_TRUE(compare_meshes(flat, bumped, o).where_ba.regions.empty());
  o.regions = 3;
  const DistanceReport same = compare_meshes(flat, flat, o);
  EXPECT_TRUE(same.where_ab.regions.empty());
  EXPECT_EQ(same.where_ab.worst_1, 0.0);
}

TEST(SurfaceDistance, ReportsAreDeterministic) {
  const TriangleMesh a = random_soup(2000, 21), b = random_soup(2000, 22);
  CompareOptions o;
  o.samples = 50000;
  o.seed = 9;
  o.regions = 5;
  const DistanceReport r1 = compare_meshes(a, b, o);
  EXPECT_EQ(r1.where_ba.regions.size(), 5u);
  DistanceReport r2;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    r2 = compare_meshes(a, b, o);
  }
  const DistanceReport r3 = compare_meshes(a, b, o);
  for (const DistanceReport* r : {&std::as_const(r2), &r3}) {
    ASSERT_EQ(r->where_ba.regions.size(), r1.where_ba.regions.size());
    for (size_t i = 0; i < r1.where_ba.regions.size(); ++i) {
      EXPECT_EQ(r->where_ba.regions[i].share, r1.where_ba.regions[i].share);
      EXPECT_EQ(r->where_ba.regions[i].center, r1.where_ba.regions[i].center);
    }
    EXPECT_EQ(r->where_ab.worst_0_1, r1.where_ab.worst_0_1);
    EXPECT_EQ(r->rms_ab, r1.rms_ab);
    EXPECT_EQ(r->rms_ba, r1.rms_ba);
    EXPECT_EQ(r->hausdorff_ab, r1.hausdorff_ab);
    EXPECT_EQ(r->hausdorff_ba, r1.hausdorff_ba);
    EXPECT_EQ(r->psnr_rms, r1.psnr_rms);
    EXPECT_EQ(r->psnr_hausdorff, r1.psnr_hausdorff);
  }
  const std::vector<SurfaceSample> s1 = sample_surface(a, 5000, 9), s2 = sample_surface(a, 5000, 9);
  ASSERT_EQ(s1.size(), s2.size());
  for (size_t i = 0; i < s1.size(); ++i) ASSERT_EQ(s1[i].position, s2[i].position);
  o.seed = 10;
  const DistanceReport other = compare_meshes(a, b, o);
  EXPECT_NE(other.rms_ab, r1.rms_ab);  // other samples...
  EXPECT_NEAR(other.rms_ab, r1.rms_ab, 0.05 * r1.rms_ab);  // ... the same estimate
}

TEST(SurfaceDistance, CompareUsesTheSamplesItDescribes) {
  // The one-sided values are those of sample_surface's samples measured by brute force.
  const TriangleMesh a = random_soup(300, 31), b = random_soup(300, 32);
  CompareOptions o;
  o.samples = 3000;
  o.seed = 4;
  const DistanceReport r = compare_meshes(a, b, o);
  double sum = 0, max2 = 0;
  for (const SurfaceSample& s : sample_surface(a, o.samples, o.seed)) {
    const double d2 = brute_force(b, s.position).distance2;
    sum += s.weight * d2;
    max2 = std::max(max2, d2);
  }
  EXPECT_NEAR(r.rms_ab, std::sqrt(sum), 1e-12 * r.rms_ab);
  EXPECT_EQ(r.hausdorff_ab, std::sqrt(max2));
}

TEST(SurfaceDistance, SharedBunnyAgainstItselfAndShifted) {
  OOC_SHARED_MESH(path, "bunny.ply");
  const TriangleMesh bunny = load_mesh(path);
  CompareOptions o;
  o.samples = 200000;
  const DistanceReport self = compare_meshes(bunny, bunny, o);
  EXPECT_LE(self.hausdorff_sym, 1e-12 * self.diagonal_a);
  EXPECT_NEAR(self.diagonal_a, 0.250247, 1e-6);

  TriangleMesh shifted = bunny;
  for (Vec3f& p : shifted.positions) p.x += 1e-4f;
  const DistanceReport r = compare_meshes(bunny, shifted, o);
  // Every point has its translate at 1e-4 (up to the float rounding of the shifted copy), and the
  // nearest point is usually nearer: only the component along the normal counts on flat parts.
  const double bound = 1e-4 + 2e-8;
  for (double v : {r.rms_ab, r.rms_ba, r.hausdorff_ab, r.hausdorff_ba}) {
    EXPECT_GT(v, 1e-6);
    EXPECT_LE(v, bound);
  }
  EXPECT_LT(r.rms_ab, 0.9e-4);
  EXPECT_EQ(r.rms_sym, std::max(r.rms_ab, r.rms_ba));
  EXPECT_EQ(r.hausdorff_sym, std::max(r.hausdorff_ab, r.hausdorff_ba));
  EXPECT_NEAR(r.psnr_rms, 20 * std::log10(r.diagonal_a / r.rms_sym), 1e-9);
}

TEST(CompareTool, ReportsAndJson) {
  ScratchDir dir;
  write_ply(dir.file("a.ply"), grid(10, 10, 0.0f));
  write_ply(dir.file("b.ply"), grid(10, 10, 0.01f));
  auto r = run_command(tool_path("ooc-compare") + " " + dir.file("a.ply") + " " + dir.file("b.ply") + " --samples 20k");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* line : {"rms a->b: 0.00999999", "rms b->a: 0.00999999", "rms symmetric: 0.00999999",
                           "hausdorff a->b: 0.00999999", "hausdorff b->a: 0.00999999",
                           "hausdorff symmetric: 0.00999999", "diagonal a: 1.41421356", "psnr rms: 43.010 dB",
                           "psnr hausdorff: 43.010 dB", "samples a: 20000"})
    EXPECT_NE(r.output.find(line), std::string::npos) << line << "\n" << r.output;
  r = run_command(tool_path("ooc-compare") + " " + dir.file("a.ply") + " " + dir.file("a.ply") + " --samples 5000 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["rms_sym"].get<double>(), 0.0);
  EXPECT_EQ(j["psnr_rms_db"], "inf");
  EXPECT_EQ(j["a"]["samples"].get<uint64_t>(), 5000u);
  r = run_command(tool_path("ooc-compare") + " " + dir.file("a.ply") + " " + dir.file("a.ply") + " --samples 5000");
  EXPECT_NE(r.output.find("psnr rms: inf\n"), std::string::npos) << r.output;

  // --where: a bump on B at (0.5, 0.5) is where b->a's squared distance lies.
  TriangleMesh bumped = grid(10, 10, 0.0f);
  bumped.positions[5 * 11 + 5].z = 0.05f;
  write_ply(dir.file("bump.ply"), bumped);
  r = run_command(tool_path("ooc-compare") + " " + dir.file("a.ply") + " " + dir.file("bump.ply") + " --samples 20k --where 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("where b->a: the worst 0.1% of triangles hold"), std::string::npos) << r.output;
  r = run_command(tool_path("ooc-compare") + " " + dir.file("a.ply") + " " + dir.file("bump.ply") + " --samples 20k --where 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json w = nlohmann::json::parse(r.output);
  ASSERT_EQ(w["where_ba"]["regions"].size(), 2u);
  // The bump's six triangles (3% of B's) hold all of it; each is larger than a cell (1/64 of the
  // diagonal), so each region holds about one of them.
  EXPECT_GT(w["where_ba"]["regions"][0]["share"].get<double>(), 0.1);
  EXPECT_NEAR(w["where_ba"]["regions"][0]["center"][0].get<double>(), 0.5, 0.1);
  EXPECT_NEAR(w["where_ba"]["regions"][0]["center"][1].get<double>(), 0.5, 0.1);
  EXPECT_GT(w["where_ba"]["worst_1_percent_share"].get<double>(), 0.25);
}

TEST(CompareTool, BadInputFailsClearly) {
  ScratchDir dir;
  write_ply(dir.file("a.ply"), grid(4, 4, 0.0f));
  const std::string tool = tool_path("ooc-compare") + " ";
  auto r = run_command(tool + dir.file("a.ply") + " " + dir.file("missing.ply"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("ooc-compare: error: " + dir.file("missing.ply")), std::string::npos) << r.output;

  for (const std::string where : {"0", "-1", "1001", "many"}) {
    r = run_command(tool + dir.file("a.ply") + " " + dir.file("a.ply") + " --where " + where);
    EXPECT_EQ(r.exit_code, 2) << where << ": " << r.output;
    EXPECT_NE(r.output.find("--where"), std::string::npos) << where << ": " << r.output;
  }
  for (const std::string samples : {"0", "-3", "banana", "1e11", "1e30"}) {
    r = run_command(tool + dir.file("a.ply") + " " + dir.file("a.ply") + " --samples " + samples);
    EXPECT_EQ(r.exit_code, 2) << samples << ": " << r.output;
    EXPECT_NE(r.output.find("ooc-compare: error: --samples"), std::string::npos) << samples << ": " << r.output;
  }

  TriangleMesh points;
  points.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  write_ply(dir.file("points.ply"), points);
  r = run_command(tool + dir.file("points.ply") + " " + dir.file("a.ply"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("points.ply: no triangles"), std::string::npos) << r.output;

  TriangleMesh flat = points;
  flat.positions[2] = {2, 0, 0};
  flat.triangles = {{0, 1, 2}};
  write_ply(dir.file("flat.ply"), flat);
  r = run_command(tool + dir.file("a.ply") + " " + dir.file("flat.ply"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("flat.ply: zero surface area"), std::string::npos) << r.output;

  write_bytes(dir.file("bad.ply"), "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                                   "property float z\nend_header\n0 0 0\n0 nan 0\n");
  r = run_command(tool + dir.file("bad.ply") + " " + dir.file("a.ply"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("bad.ply: element 'vertex' record 1"), std::string::npos) << r.output;

  r = run_command(tool + dir.file("a.ply"));  // one mesh only
  EXPECT_EQ(r.exit_code, 2) << r.output;
}

}  // namespace
}  // namespace ooc::test
