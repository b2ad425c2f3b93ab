#include "ooc/surface_distance.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <utility>

#include "ooc/error.h"
#include "ooc/radix_sort.h"

namespace ooc {

// ---------------------------------------------------------------------------------------------------
// Closest points

Vec3d closest_point_on_segment(const Vec3d& p, const Vec3d& a, const Vec3d& b) {
  const Vec3d ab = b - a;
  const double len2 = dot(ab, ab);
  if (!(len2 > 0)) return a;
  return a + ab * std::clamp(dot(p - a, ab) / len2, 0.0, 1.0);
}

namespace {

Vec3d closest_on_edges(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  Vec3d best = closest_point_on_segment(p, a, b);
  double best_d2 = squared_length(p - best);
  for (const auto& [s, t] : {std::pair{&b, &c}, std::pair{&c, &a}}) {
    const Vec3d q = closest_point_on_segment(p, *s, *t);
    const double d2 = squared_length(p - q);
    if (d2 < best_d2) best = q, best_d2 = d2;
  }
  return best;
}

}  // namespace

Vec3d closest_point_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  // Ericson's Voronoi regions. The vertex tests are exact for any triangle, flat or not (they are the
  // optimality conditions of a vertex over the convex hull); the edge and face formulas divide by
  // quantities that vanish with an edge or with the area, and a zero or sliver triangle goes to its
  // edges there instead, so the common case pays for no degeneracy test.
  const Vec3d ab = b - a, ac = c - a;
  const Vec3d ap = p - a;
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3d bp = p - b;
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double den = d1 - d3;  // |ab|^2 in exact arithmetic
    return den > 0 ? a + ab * (d1 / den) : closest_on_edges(p, a, b, c);
  }
  const Vec3d cp = p - c;
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double den = d2 - d6;  // |ac|^2
    return den > 0 ? a + ac * (d2 / den) : closest_on_edges(p, a, b, c);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    const double den = (d4 - d3) + (d5 - d6);  // |bc|^2
    return den > 0 ? b + (c - b) * ((d4 - d3) / den) : closest_on_edges(p, a, b, c);
  }
  // The face region. Project on the plane rather than use Ericson's barycentric form (vb, vc over
  // va + vb + vc): that sum is |n|^2 made of products of size |ab| |ap|, which cancel when p is far
  // from a small triangle, while the projection errs by a rounding of |ap|, relative to the distance.
  const Vec3d n = cross(ab, ac);
  const double nn = dot(n, n);
  if (!(nn > kSliverSine2 * dot(ab, ab) * dot(ac, ac))) return closest_on_edges(p, a, b, c);
  return p - n * (dot(ap, n) / nn);
}

// ---------------------------------------------------------------------------------------------------
// Bounding-volume hierarchy

static_assert(sizeof(TriangleBvh::Node) == 32);

namespace {

void check_indices(const TriangleMesh& m, const char* who) {
  for (size_t t = 0; t < m.triangles.size(); ++t)
    for (uint32_t v : m.triangles[t])
      if (v >= m.positions.size())
        fail(ErrorKind::invalid_argument, std::string(who) + ": triangle " + std::to_string(t) + " uses vertex " +
                                              std::to_string(v) + " of " + std::to_string(m.positions.size()));
}

constexpr uint32_t kLeafTriangles = 4;
constexpr uint32_t kParallelBuildTriangles = 16384;
// Splits follow the Morton order of the box centres (21 bits per axis): at most 63 levels of bit
// splits, then median splits of equal codes, which halve the count: at most 63 + 32 levels for 2^32
// triangles, within the query stack.
constexpr int kMortonBits = 21;
constexpr int kMaxStack = 96;

struct FloatBox {
  float lo[3] = {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(),
                 std::numeric_limits<float>::infinity()};
  float hi[3] = {-std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                 -std::numeric_limits<float>::infinity()};
  void add(const FloatBox& b) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], b.lo[k]);
      hi[k] = std::max(hi[k], b.hi[k]);
    }
  }
  double center(int k) const { return 0.5 * (static_cast<double>(lo[k]) + static_cast<double>(hi[k])); }
};

// The 21 low bits of v, two zero bits after each.
uint64_t spread_bits(uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffull;
  v = (v | v << 16) & 0x1f0000ff0000ffull;
  v = (v | v << 8) & 0x100f00f00f00f00full;
  v = (v | v << 4) & 0x10c30c30c30c30c3ull;
  v = (v | v << 2) & 0x1249249249249249ull;
  return v;
}

// Sorts (code, index) pairs whose indices ascend, by code then index (the radix sort is stable, so
// equal codes keep their index order).
void sort_by_code(std::vector<std::pair<uint64_t, uint32_t>>& keyed) {
  radix_sort_by_key(keyed, [](const std::pair<uint64_t, uint32_t>& k) { return k.first; });
}

// Subtrees are built into their own arrays, indices relative to their root, so that the two halves of
// a large node can be built in parallel and the result is the same array as a sequential build.
// The references are sorted once by the Morton code of their box's centre (ties by index): a node is a
// range of them, split where the highest bit its codes differ in changes (a spatial median split of
// an octree cell, so the build is a sort and a linear pass, not a partition per level; the binned
// surface area heuristic it replaced cost 3k instructions per triangle, 6-9% of a remesh, for queries
// a few percent faster).
struct TriangleRef {
  FloatBox box;
  uint32_t triangle;
};

struct Builder {
  const std::vector<TriangleRef>& refs;  // slot -> triangle (or block), in Morton order
  const std::vector<uint64_t>& codes;    // their codes, ascending
  // Block mode (block > 1): refs are blocks of `block` consecutive triangles, each a 1:4 subdivision
  // hierarchy in order; a node of one block becomes that block's tree, split by halving its range.
  uint32_t block = 1;
  const std::vector<FloatBox>* triangle_boxes = nullptr;

  // Appends the subtree over slots [begin, end) to `out` (its root at out.size()); returns its depth.
  int build(uint32_t begin, uint32_t end, std::vector<TriangleBvh::Node>& out) const {
    const uint32_t n = end - begin;
    if (block > 1 && n == 1) return build_block(refs[begin].triangle * block, begin * block, block, out);
    const size_t self = out.size();
    out.push_back(TriangleBvh::Node{});
    if (block == 1 && n <= kLeafTriangles) {
      FloatBox box;
      for (uint32_t i = begin; i < end; ++i) box.add(refs[i].box);
      set_box(out[self], box);
      out[self].offset = begin;
      out[self].count = n;
      return 1;
    }
    const uint32_t mid = split(begin, end);
    int dl = 0, dr = 0;
    if (n >= kParallelBuildTriangles) {
      std::vector<TriangleBvh::Node> left, right;
      tbb::parallel_invoke([&] { dl = build(begin, mid, left); }, [&] { dr = build(mid, end, right); });
      append(left, out);
      out[self].offset = static_cast<uint32_t>(out.size());
      append(right, out);
    } else {
      dl = build(begin, mid, out);
      out[self].offset = static_cast<uint32_t>(out.size());
      dr = build(mid, end, out);
    }
    join_children(out, self);
    return 1 + std::max(dl, dr);
  }

  // The tree over `n` triangles from `first` on, at slots from `slot` on: halves of the range down to
  // leaves of four (the four children of one triangle), boxes from the children up. Returns its depth.
  int build_block(uint32_t first, uint32_t slot, uint32_t n, std::vector<TriangleBvh::Node>& out) const {
    const size_t self = out.size();
    out.push_back(TriangleBvh::Node{});
    if (n <= kLeafTriangles) {
      FloatBox box;
      for (uint32_t i = 0; i < n; ++i) box.add((*triangle_boxes)[first + i]);
      set_box(out[self], box);
      out[self].offset = slot;
      out[self].count = n;
      return 1;
    }
    const uint32_t half = n / 2;
    const int dl = build_block(first, slot, half, out);
    out[self].offset = static_cast<uint32_t>(out.size());
    const int dr = build_block(first + half, slot + half, n - half, out);
    join_children(out, self);
    return 1 + std::max(dl, dr);
  }

  static void set_box(TriangleBvh::Node& node, const FloatBox& box) {
    std::copy(box.lo, box.lo + 3, node.lo);
    std::copy(box.hi, box.hi + 3, node.hi);
  }

  // An inner node's box from its children's (the left one follows it).
  static void join_children(std::vector<TriangleBvh::Node>& out, size_t self) {
    const TriangleBvh::Node& left = out[self + 1];
    const TriangleBvh::Node& right = out[out[self].offset];
    for (int k = 0; k < 3; ++k) {
      out[self].lo[k] = std::min(left.lo[k], right.lo[k]);
      out[self].hi[k] = std::max(left.hi[k], right.hi[k]);
    }
  }

  static void append(const std::vector<TriangleBvh::Node>& sub, std::vector<TriangleBvh::Node>& out) {
    const uint32_t base = static_cast<uint32_t>(out.size());
    for (TriangleBvh::Node node : sub) {
      if (node.count == 0) node.offset += base;  // leaves hold slots, which do not move
      out.push_back(node);
    }
  }

  // Where the highest bit in which the range's codes differ turns from 0 to 1 (the codes share every
  // bit above it); the middle when all codes are equal.
  uint32_t split(uint32_t begin, uint32_t end) const {
    const uint64_t first = codes[begin], last = codes[end - 1];
    if (first == last) return begin + (end - begin) / 2;
    const uint64_t bit = uint64_t{1} << (63 - __builtin_clzll(first ^ last));
    const auto it = std::partition_point(codes.begin() + begin, codes.begin() + end, [&](uint64_t c) { return (c & bit) == 0; });
    return static_cast<uint32_t>(it - codes.begin());
  }
};

inline double axis_gap(float lo, float hi, double x) {
  return std::max(0.0, std::max(static_cast<double>(lo) - x, x - static_cast<double>(hi)));
}

inline double box_distance2(const TriangleBvh::Node& node, const Vec3d& p) {
  const double dx = axis_gap(node.lo[0], node.hi[0], p.x);
  const double dy = axis_gap(node.lo[1], node.hi[1], p.y);
  const double dz = axis_gap(node.lo[2], node.hi[2], p.z);
  return dx * dx + dy * dy + dz * dz;
}

}  // namespace

TriangleBvh::TriangleBvh(const TriangleMesh& mesh, uint32_t block) {
  const size_t count = mesh.triangles.size();
  if (count >= kNoTriangle)
    fail(ErrorKind::resource, "TriangleBvh: " + std::to_string(count) + " triangles: at most 2^32 - 2 are supported");
  for (const Vec3f& q : mesh.positions) {
    if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z))
      fail(ErrorKind::invalid_argument, "TriangleBvh: a vertex has a NaN or infinite coordinate");
  }
  check_indices(mesh, "TriangleBvh");
  if (block == 0 || count % block != 0)
    fail(ErrorKind::invalid_argument, "TriangleBvh: " + std::to_string(count) + " triangles are not blocks of " + std::to_string(block));
  std::vector<FloatBox> boxes(count);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 4096), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t t = r.begin(); t != r.end(); ++t)
      for (uint32_t v : mesh.triangles[t]) {
        const Vec3f& q = mesh.positions[v];
        for (int k = 0; k < 3; ++k) {
          boxes[t].lo[k] = std::min(boxes[t].lo[k], q[k]);
          boxes[t].hi[k] = std::max(boxes[t].hi[k], q[k]);
        }
      }
  });
  // The references the tree orders: triangles, or blocks with the box of their triangles.
  std::vector<TriangleRef> unsorted(count / block);
  double clo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, chi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (size_t i = 0; i < unsorted.size(); ++i) {
    unsorted[i].triangle = static_cast<uint32_t>(i);
    for (size_t t = i * block; t < (i + 1) * block; ++t) unsorted[i].box.add(boxes[t]);
    for (int k = 0; k < 3; ++k) {
      clo[k] = std::min(clo[k], unsorted[i].box.center(k));
      chi[k] = std::max(chi[k], unsorted[i].box.center(k));
    }
  }
  // Morton codes in the centres' box, one scale for all axes (an octree of cubes).
  const double extent = std::max({chi[0] - clo[0], chi[1] - clo[1], chi[2] - clo[2], 0.0});
  const double scale = extent > 0 ? double((1u << kMortonBits) - 1) / extent : 0.0;
  std::vector<std::pair<uint64_t, uint32_t>> keyed(unsorted.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, unsorted.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i) {
      uint64_t code = 0;
      for (int k = 0; k < 3; ++k) {
        const double x = std::clamp((unsorted[i].box.center(k) - clo[k]) * scale, 0.0, double((1u << kMortonBits) - 1));
        code |= spread_bits(static_cast<uint64_t>(x)) << (2 - k);
      }
      keyed[i] = {code, static_cast<uint32_t>(i)};
    }
  });
  sort_by_code(keyed);  // a total order: the tree is a function of the mesh alone
  std::vector<TriangleRef> refs(unsorted.size());
  std::vector<uint64_t> codes(unsorted.size());
  for (size_t i = 0; i < keyed.size(); ++i) {
    refs[i] = unsorted[keyed[i].second];
    codes[i] = keyed[i].first;
  }
  std::vector<TriangleRef>().swap(unsorted);
  std::vector<std::pair<uint64_t, uint32_t>>().swap(keyed);
  if (count > 0) {
    nodes_.reserve(count);  // about 2 n / 3 nodes with leaves of 3 on average
    const Builder builder{refs, codes, block, &boxes};
    depth_ = builder.build(0, static_cast<uint32_t>(refs.size()), nodes_);
    nodes_.shrink_to_fit();
  }
  order_.resize(count);
  for (size_t slot = 0; slot < count; ++slot) order_[slot] = refs[slot / block].triangle * block + static_cast<uint32_t>(slot % block);
  std::vector<TriangleRef>().swap(refs);
  corners_.resize(count * 9);
  slot_of_.resize(count);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 4096), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t s = r.begin(); s != r.end(); ++s) {
      const uint32_t t = order_[s];
      slot_of_[t] = static_cast<uint32_t>(s);
      for (int c = 0; c < 3; ++c) {
        const Vec3f& q = mesh.positions[mesh.triangles[t][c]];
        corners_[s * 9 + c * 3 + 0] = q.x;
        corners_[s * 9 + c * 3 + 1] = q.y;
        corners_[s * 9 + c * 3 + 2] = q.z;
      }
    }
  });
}

Box3 TriangleBvh::bounds() const {
  Box3 b;
  if (!nodes_.empty()) {
    b.add(Vec3d(nodes_[0].lo[0], nodes_[0].lo[1], nodes_[0].lo[2]));
    b.add(Vec3d(nodes_[0].hi[0], nodes_[0].hi[1], nodes_[0].hi[2]));
  }
  return b;
}

ClosestHit TriangleBvh::closest(const Vec3d& p, uint32_t hint) const {
  ClosestHit best;
  if (nodes_.empty()) return best;
  auto test_slot = [&](uint32_t slot) {
    const float* c = &corners_[size_t{slot} * 9];
    const Vec3d a(c[0], c[1], c[2]), b(c[3], c[4], c[5]), d(c[6], c[7], c[8]);
    const Vec3d q = closest_point_on_triangle(p, a, b, d);
    const double d2 = squared_length(p - q);
    if (d2 < best.distance2) {
      best.distance2 = d2;
      best.point = q;
      best.triangle = order_[slot];
    }
  };
  if (hint < slot_of_.size()) test_slot(slot_of_[hint]);

  // Depth-first, nearer child first; a node is skipped when its box is no nearer than the best so far
  // (so it cannot hold a strictly nearer triangle), checked again when it is popped.
  struct Pending {
    uint32_t node;
    double distance2;
  };
  Pending stack[kMaxStack];
  int top = 0;
  uint32_t node = 0;
  if (!(box_distance2(nodes_[0], p) < best.distance2)) return best;
  for (;;) {
    const Node& n = nodes_[node];
    if (n.count > 0) {
      for (uint32_t s = n.offset; s < n.offset + n.count; ++s) test_slot(s);
    } else {
      uint32_t near = node + 1, far = n.offset;
      double dn = box_distance2(nodes_[near], p), df = box_distance2(nodes_[far], p);
      if (df < dn) std::swap(near, far), std::swap(dn, df);
      if (dn < best.distance2) {
        if (df < best.distance2) stack[top++] = {far, df};
        node = near;
        continue;
      }
    }
    for (;;) {
      if (top == 0) return best;
      const Pending& next = stack[--top];
      if (next.distance2 < best.distance2) {
        node = next.node;
        break;
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------------
// Sampling

namespace {

uint64_t mix64(uint64_t x) {  // splitmix64's finalizer: a counter-based generator, no state to share
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}
double unit_interval(uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }  // [0, 1)

enum Salt : uint64_t { kFaceStart = 1, kEdgeStart, kVertexStart, kFacePoint, kEdgePoint };
uint64_t stream_key(uint64_t seed, Salt salt, uint64_t element) { return mix64(mix64(seed ^ mix64(salt)) ^ element); }

double triangle_area(const TriangleMesh& m, const Triangle& t) {
  const Vec3d a(m.positions[t[0]]), b(m.positions[t[1]]), c(m.positions[t[2]]);
  return 0.5 * length(cross(b - a, c - a));
}

// Systematic sampling along a cumulative measure: element i gets the samples whose index is in
// [first[i], first[i + 1]), which is floor or ceiling of its share, and every run of elements gets
// its share to within one sample (stratification along the element order).
std::vector<uint64_t> systematic_starts(const std::vector<double>& measure, uint64_t samples, double start) {
  std::vector<uint64_t> first(measure.size() + 1);
  double total = 0;
  for (double m : measure) total += m;
  double cumulative = 0;
  const double n = static_cast<double>(samples);
  for (size_t i = 0; i < measure.size(); ++i) {
    // cumulative / total is monotone and reaches exactly 1 at the end; the min keeps rounding at
    // huge counts from handing out one sample too many.
    first[i] = std::min(samples, static_cast<uint64_t>(std::floor(n * (cumulative / total) + start)));
    cumulative += measure[i];
  }
  first[measure.size()] = samples;
  return first;
}

// Everything needed to produce any sample of a mesh from its global index: faces [0, counts.faces),
// then edges, then vertices.
class Sampler {
 public:
  Sampler(const TriangleMesh& mesh, uint64_t samples, uint64_t seed) : mesh_(mesh), seed_(seed) {
    if (samples < 1 || samples > kMaxSamples)
      fail(ErrorKind::invalid_argument, "samples: " + std::to_string(samples) + " is outside [1, " +
                                            std::to_string(kMaxSamples) + "]");
    if (mesh.triangles.empty()) fail(ErrorKind::unsupported, "surface sampling: the mesh has no triangles");
    check_indices(mesh, "surface sampling");
    const size_t face_count = mesh.triangles.size();

    std::vector<double> areas(face_count);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, face_count, 8192), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t t = r.begin(); t != r.end(); ++t) areas[t] = triangle_area(mesh, mesh.triangles[t]);
    });
    double area = 0;
    for (double a : areas) area += a;
    if (!(area > 0)) fail(ErrorKind::unsupported, "surface sampling: the mesh has zero area (every triangle is degenerate)");

    // Unique undirected edges, sorted: each one is sampled once however many triangles share it.
    edges_.reserve(face_count * 3);
    for (const Triangle& t : mesh.triangles) {
      for (int k = 0; k < 3; ++k) {
        const uint32_t u = t[k], v = t[(k + 1) % 3];
        if (u != v) edges_.push_back(uint64_t{std::min(u, v)} << 32 | std::max(u, v));
      }
    }
    tbb::parallel_sort(edges_.begin(), edges_.end());
    edges_.erase(std::unique(edges_.begin(), edges_.end()), edges_.end());
    std::vector<double> lengths(edges_.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, edges_.size(), 8192), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t e = r.begin(); e != r.end(); ++e) {
        const auto [a, b] = edge(e);
        lengths[e] = length(b - a);
      }
    });

    std::vector<uint8_t> used(mesh.positions.size(), 0);
    for (const Triangle& t : mesh.triangles) used[t[0]] = used[t[1]] = used[t[2]] = 1;
    for (size_t v = 0; v < used.size(); ++v)
      if (used[v]) vertices_.push_back(static_cast<uint32_t>(v));

    // Area > 0 implies an edge of positive length, so edges can always take their share.
    counts_.vertices = std::min<uint64_t>(vertices_.size(), samples / 20);
    counts_.edges = samples * 3 / 20;
    counts_.faces = samples - counts_.vertices - counts_.edges;
    face_first_ = systematic_starts(areas, counts_.faces, unit_interval(stream_key(seed, kFaceStart, 0)));
    edge_first_ = systematic_starts(lengths, counts_.edges, unit_interval(stream_key(seed, kEdgeStart, 0)));
    vertex_offset_ = counts_.vertices == 0 ? 0 : stream_key(seed, kVertexStart, 0) % counts_.vertices;
  }

  const SampleCounts& counts() const { return counts_; }
  uint64_t total() const { return counts_.total(); }

  // Calls fn(sample) for the samples with global index in [g0, g1), in index order.
  template <class Fn>
  void generate(uint64_t g0, uint64_t g1, Fn&& fn) const {
    const uint64_t f_end = counts_.faces, e_end = f_end + counts_.edges;
    if (g0 < f_end) emit_faces(g0, std::min(g1, f_end), fn);
    if (g1 > f_end && g0 < e_end) emit_edges(std::max(g0, f_end) - f_end, std::min(g1, e_end) - f_end, fn);
    if (g1 > e_end) emit_vertices(std::max(g0, e_end) - e_end, g1 - e_end, fn);
  }

 private:
  std::pair<Vec3d, Vec3d> edge(size_t e) const {
    return {Vec3d(mesh_.positions[edges_[e] >> 32]), Vec3d(mesh_.positions[edges_[e] & 0xffffffffu])};
  }

  template <class Fn>
  void emit_faces(uint64_t s0, uint64_t s1, Fn& fn) const {
    const double weight = 1.0 / static_cast<double>(counts_.faces);
    size_t t = static_cast<size_t>(std::upper_bound(face_first_.begin(), face_first_.end(), s0) - face_first_.begin()) - 1;
    for (uint64_t s = s0; s < s1; ++t) {
      const uint64_t first = face_first_[t], k = face_first_[t + 1] - first;
      if (k == 0) continue;
      const Triangle& tri = mesh_.triangles[t];
      const Vec3d a(mesh_.positions[tri[0]]), b(mesh_.positions[tri[1]]), c(mesh_.positions[tri[2]]);
      const Vec3d ab = b - a, ac = c - a;
      const uint64_t key = stream_key(seed_, kFacePoint, t);
      for (; s < s1 && s < first + k; ++s) {
        const uint64_t j = s - first;
        const uint64_t h1 = mix64(key ^ j), h2 = mix64(h1);
        // sqrt maps uniform u1 to uniform area, so strata of u1 are bands of equal area across the
        // triangle: k samples in one triangle do not clump.
        const double u1 = (static_cast<double>(j) + unit_interval(h1)) / static_cast<double>(k);
        const double u2 = unit_interval(h2);
        const double r = std::sqrt(u1);
        fn(SurfaceSample{a + ab * (r * (1 - u2)) + ac * (r * u2), weight, SampleKind::face, static_cast<uint32_t>(t)});
      }
    }
  }

  template <class Fn>
  void emit_edges(uint64_t s0, uint64_t s1, Fn& fn) const {
    size_t e = static_cast<size_t>(std::upper_bound(edge_first_.begin(), edge_first_.end(), s0) - edge_first_.begin()) - 1;
    for (uint64_t s = s0; s < s1; ++e) {
      const uint64_t first = edge_first_[e], k = edge_first_[e + 1] - first;
      if (k == 0) continue;
      const auto [a, b] = edge(e);
      const uint64_t key = stream_key(seed_, kEdgePoint, e);
      for (; s < s1 && s < first + k; ++s) {
        const uint64_t j = s - first;
        const double t = (static_cast<double>(j) + unit_interval(mix64(key ^ j))) / static_cast<double>(k);
        fn(SurfaceSample{a + (b - a) * t, 0.0, SampleKind::edge, static_cast<uint32_t>(e)});
      }
    }
  }

  template <class Fn>
  void emit_vertices(uint64_t s0, uint64_t s1, Fn& fn) const {
    const uint64_t v_count = vertices_.size();
    for (uint64_t j = s0; j < s1; ++j) {
      // Evenly spread over the vertex order; every vertex when the counts are equal.
      const uint32_t v = vertices_[(j * v_count + vertex_offset_) / counts_.vertices];
      fn(SurfaceSample{Vec3d(mesh_.positions[v]), 0.0, SampleKind::vertex, v});
    }
  }

  const TriangleMesh& mesh_;
  uint64_t seed_;
  SampleCounts counts_;
  std::vector<uint64_t> face_first_;  // per triangle, + 1
  std::vector<uint64_t> edges_;       // (min << 32 | max) vertex pairs, sorted, unique
  std::vector<uint64_t> edge_first_;  // per edge, + 1
  std::vector<uint32_t> vertices_;    // referenced vertices, ascending
  uint64_t vertex_offset_ = 0;
};

constexpr uint64_t kBlockSamples = 4096;  // fixed blocks: the sums do not depend on the thread count

struct OneSided {
  double rms = 0, hausdorff = 0;
};

// `per_triangle`, when given: the face samples' squared distances summed per triangle of the sampled mesh.
OneSided measure(const Sampler& sampler, const TriangleBvh& target, std::vector<double>* per_triangle = nullptr) {
  struct Partial {
    double face_sum2 = 0, max2 = 0;
    std::vector<std::pair<uint32_t, double>> runs;  // (triangle, sum) of consecutive face samples
  };
  const uint64_t total = sampler.total();
  const size_t blocks = static_cast<size_t>((total + kBlockSamples - 1) / kBlockSamples);
  std::vector<Partial> partials(blocks);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks, 1), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t block = r.begin(); block != r.end(); ++block) {
      Partial part;
      uint32_t hint = kNoTriangle;  // consecutive samples are close: the last answer bounds the next
      sampler.generate(block * kBlockSamples, std::min(total, (block + 1) * kBlockSamples), [&](const SurfaceSample& s) {
        const ClosestHit hit = target.closest(s.position, hint);
        hint = hit.triangle;
        if (s.kind == SampleKind::face) {
          part.face_sum2 += hit.distance2;
          if (per_triangle) {
            if (part.runs.empty() || part.runs.back().first != s.element) part.runs.push_back({s.element, 0.0});
            part.runs.back().second += hit.distance2;
          }
        }
        part.max2 = std::max(part.max2, hit.distance2);
      });
      partials[block] = std::move(part);
    }
  });
  double sum2 = 0, max2 = 0;
  // In block order: the same sums whatever the thread count.
  for (const Partial& p : partials) {
    sum2 += p.face_sum2;
    max2 = std::max(max2, p.max2);
    if (per_triangle)
      for (const auto& [t, d2] : p.runs) (*per_triangle)[t] += d2;
  }
  return {std::sqrt(sum2 / static_cast<double>(sampler.counts().faces)), std::sqrt(max2)};
}

ErrorLocalization localize(const TriangleMesh& mesh, const std::vector<double>& per_triangle, double cell, uint32_t regions) {
  ErrorLocalization where;
  double total = 0;
  for (double d2 : per_triangle) total += d2;
  if (!(total > 0)) return where;
  std::vector<double> sorted(per_triangle);
  std::sort(sorted.begin(), sorted.end(), std::greater<>());
  auto share_of_worst = [&](double fraction) {
    const auto n = std::max<size_t>(1, static_cast<size_t>(std::ceil(fraction * static_cast<double>(sorted.size()))));
    double s = 0;
    for (size_t i = 0; i < n && i < sorted.size(); ++i) s += sorted[i];
    return s / total;
  };
  where.worst_0_1 = share_of_worst(0.001);
  where.worst_1 = share_of_worst(0.01);
  struct Cell {
    double sum = 0;
    Vec3d weighted{};
  };
  std::map<std::array<int64_t, 3>, Cell> cells;
  for (size_t t = 0; t < per_triangle.size(); ++t) {
    if (!(per_triangle[t] > 0)) continue;
    const Triangle& tri = mesh.triangles[t];
    const Vec3d c = (Vec3d(mesh.positions[tri[0]]) + Vec3d(mesh.positions[tri[1]]) + Vec3d(mesh.positions[tri[2]])) * (1.0 / 3);
    const std::array<int64_t, 3> key{static_cast<int64_t>(std::floor(c.x / cell)), static_cast<int64_t>(std::floor(c.y / cell)),
                                     static_cast<int64_t>(std::floor(c.z / cell))};
    Cell& k = cells[key];
    k.sum += per_triangle[t];
    k.weighted += c * per_triangle[t];
  }
  std::vector<std::pair<double, Vec3d>> ranked;
  ranked.reserve(cells.size());
  for (const auto& [key, k] : cells) ranked.push_back({k.sum, k.weighted / k.sum});
  // Largest first; equal sums by position, so that the list is a function of the meshes.
  std::sort(ranked.begin(), ranked.end(), [](const auto& x, const auto& y) {
    if (x.first != y.first) return x.first > y.first;
    return std::tie(x.second.x, x.second.y, x.second.z) < std::tie(y.second.x, y.second.y, y.second.z);
  });
  for (size_t i = 0; i < ranked.size() && i < regions; ++i) where.regions.push_back({ranked[i].second, ranked[i].first / total});
  return where;
}

double psnr(double diagonal, double distance) {
  return distance > 0 ? 20 * std::log10(diagonal / distance) : std::numeric_limits<double>::infinity();
}

}  // namespace

double surface_area(const TriangleMesh& mesh) {
  check_indices(mesh, "surface_area");
  double area = 0;
  for (const Triangle& t : mesh.triangles) area += triangle_area(mesh, t);
  return area;
}

Box3 surface_bounds(const TriangleMesh& mesh) {
  check_indices(mesh, "surface_bounds");
  Box3 box;
  for (const Triangle& t : mesh.triangles)
    for (uint32_t v : t) box.add(mesh.positions[v]);
  return box;
}

SampleCounts plan_samples(const TriangleMesh& mesh, uint64_t samples) { return Sampler(mesh, samples, 0).counts(); }

std::vector<SurfaceSample> sample_surface(const TriangleMesh& mesh, uint64_t samples, uint64_t seed) {
  const Sampler sampler(mesh, samples, seed);
  std::vector<SurfaceSample> out(sampler.total());
  const size_t blocks = static_cast<size_t>((out.size() + kBlockSamples - 1) / kBlockSamples);
  tbb::parallel_for(size_t{0}, blocks, [&](size_t block) {
    const uint64_t g0 = block * kBlockSamples;
    uint64_t g = g0;
    sampler.generate(g0, std::min<uint64_t>(out.size(), g0 + kBlockSamples), [&](const SurfaceSample& s) { out[g++] = s; });
  });
  return out;
}

DistanceReport compare_meshes(const TriangleMesh& a, const TriangleMesh& b, const CompareOptions& options) {
  if (options.samples < 1 || options.samples > kMaxSamples)
    fail(ErrorKind::invalid_argument, "samples: " + std::to_string(options.samples) + " is outside [1, " +
                                          std::to_string(kMaxSamples) + "]");
  for (const TriangleMesh* m : {&a, &b})
    if (m->triangles.empty())
      fail(ErrorKind::unsupported, std::string("compare: mesh ") + (m == &a ? "A" : "B") + " has no triangles");
  std::unique_ptr<TriangleBvh> bvh_a, bvh_b;
  std::unique_ptr<Sampler> sampler_a, sampler_b;
  tbb::parallel_invoke([&] { bvh_a = std::make_unique<TriangleBvh>(a); },
                       [&] { bvh_b = std::make_unique<TriangleBvh>(b); },
                       [&] { sampler_a = std::make_unique<Sampler>(a, options.samples, options.seed); },
                       [&] { sampler_b = std::make_unique<Sampler>(b, options.samples, options.seed); });
  std::vector<double> per_a, per_b;
  if (options.regions > 0) {
    per_a.assign(a.triangles.size(), 0.0);
    per_b.assign(b.triangles.size(), 0.0);
  }
  const OneSided ab = measure(*sampler_a, *bvh_b, options.regions > 0 ? &per_a : nullptr);
  const OneSided ba = measure(*sampler_b, *bvh_a, options.regions > 0 ? &per_b : nullptr);
  DistanceReport r;
  r.diagonal_a = surface_bounds(a).diagonal();
  if (options.regions > 0) {
    const double cell = r.diagonal_a / 64;
    if (cell > 0) {
      r.where_ab = localize(a, per_a, cell, options.regions);
      r.where_ba = localize(b, per_b, cell, options.regions);
    }
  }
  r.rms_ab = ab.rms;
  r.rms_ba = ba.rms;
  r.hausdorff_ab = ab.hausdorff;
  r.hausdorff_ba = ba.hausdorff;
  r.rms_sym = std::max(r.rms_ab, r.rms_ba);
  r.hausdorff_sym = std::max(r.hausdorff_ab, r.hausdorff_ba);
  r.psnr_rms = psnr(r.diagonal_a, r.rms_sym);
  r.psnr_hausdorff = psnr(r.diagonal_a, r.hausdorff_sym);
  r.samples_a = sampler_a->total();
  r.samples_b = sampler_b->total();
  return r;
}

}  // namespace ooc
