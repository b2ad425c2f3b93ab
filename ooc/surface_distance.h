// Surface distance between two triangle meshes: exact closest-point queries against a bounding-volume
// hierarchy, dense deterministic sampling of faces, edges and vertices, and the one-sided and symmetric
// RMS and Hausdorff distances with their PSNR (what ooc-compare prints and what the codec is judged by).
//
// Contracts:
// - Definitions (../shared/docs/method.md): d(p, S') = min over p' in S' of |p - p'|. One-sided RMS
//   d_rms(S, S') = sqrt(1/|S| * integral over S of d(p, S')^2), one-sided Hausdorff
//   d_max(S, S') = max over p in S of d(p, S'); symmetric values are the max of the two one-sided
//   ones, separately for RMS and Hausdorff. PSNR = 20 log10(diagonal of A's box / d_sym) in dB,
//   +infinity when d_sym is 0.
// - Units: distances are in the meshes' coordinate units; nothing is normalized.
// - The integral and the max are estimated from samples of the sampled surface S (see sample_surface):
//   the RMS from the face samples alone (taken in proportion to area, so their plain mean of squared
//   distances estimates the integral), the Hausdorff from all samples: faces, edges and every sampled
//   vertex, because the farthest point of a piecewise-linear surface is usually on an edge or a vertex,
//   where area sampling never lands. The distance of each sample to the other surface is exact (double
//   precision), so the Hausdorff value is a lower bound that converges from below as samples grow.
// - Determinism: the samples and the reports are a pure function of the meshes and the options, whatever
//   the number of threads (per-element random streams, fixed blocks, sums in a fixed order).
// - Thread safety: TriangleBvh queries are const and may run concurrently; compare_meshes and
//   sample_surface run in parallel on the oneTBB pool and may be called from several threads.
// - Preconditions: triangle indices < positions.size() and finite coordinates (what the readers
//   deliver); TriangleBvh checks both and throws invalid_argument otherwise. Zero-area triangles are
//   fine: they are searched as their edges.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "ooc/geometry.h"
#include "ooc/mesh_io.h"

namespace ooc {

// The point of segment [a, b] closest to p (a when a == b).
Vec3d closest_point_on_segment(const Vec3d& p, const Vec3d& a, const Vec3d& b);

// The point of triangle (a, b, c) closest to p: Ericson's region method ("Real-Time Collision
// Detection", 5.1.5), with the face region solved as a projection on the plane (accurate for points
// far above small triangles). Where the answer would be inside a triangle whose angle at a has a sine
// below 1e-10 (zero-area ones included), the triangle is searched as its three edges: the distance then
// errs by at most its inradius.
Vec3d closest_point_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);

// That sine squared (of the angle at a, as |ab x ac|^2 / (|ab|^2 |ac|^2)) below which a triangle is
// searched as its edges: the region tests divide by quantities that vanish with the area, and at this
// flatness the edges are within 1e-10 of the face.
inline constexpr double kSliverSine2 = 1e-20;

inline constexpr uint32_t kNoTriangle = UINT32_MAX;

struct ClosestHit {
  Vec3d point{};
  double distance2 = std::numeric_limits<double>::infinity();  // squared distance from the query
  uint32_t triangle = kNoTriangle;                             // index into the mesh's triangles
};

// A bounding-volume hierarchy over the triangles of a mesh for exact closest-point queries: binned
// surface-area-heuristic splits on the widest axis of the box centres (median splits where that finds
// nothing, and from depth 48 on, so that the depth stays bounded), leaves of at most 4 triangles, a
// flat node array in depth-first order. The triangles' corners are copied in leaf order (locality; the
// mesh may go away). The tree is a function of the mesh alone, whatever the thread count. Memory: about
// 60 bytes per triangle, and 30 more while building.
//
// With block > 1 the triangles come in blocks of `block` consecutive ones, each the finest level of a
// 1:4 subdivision of one triangle in its order (the four children of a triangle together, recursively:
// SemiRegularMesh's finest faces, block = 4^levels): the tree's top sorts the blocks as above, and
// each block's subtree is its subdivision hierarchy (halves of its range), built in linear time. The
// answers are the same (exact); only the pruning differs.
class TriangleBvh {
 public:
  explicit TriangleBvh(const TriangleMesh& mesh, uint32_t block = 1);

  // The closest point of the mesh to p: distance2 is the minimum over all triangles of the squared
  // distance that closest_point_on_triangle gives (ties may name either triangle). hint, when it is a
  // triangle index, is tried first as a bound: the previous answer for a nearby point makes most of
  // the tree fall away; it never changes the distance. An empty mesh gives distance2 = +infinity.
  ClosestHit closest(const Vec3d& p, uint32_t hint = kNoTriangle) const;

  size_t triangle_count() const { return order_.size(); }
  size_t node_count() const { return nodes_.size(); }
  int depth() const { return depth_; }  // levels of the tree (1: the root is a leaf)
  Box3 bounds() const;

  // 32 bytes. float boxes lose nothing: the corners are floats.
  struct Node {
    float lo[3];
    uint32_t offset;  // inner: the right child (the left one follows the node); leaf: first slot
    float hi[3];
    uint32_t count;   // triangles of a leaf; 0 for an inner node
  };

 private:
  std::vector<Node> nodes_;
  std::vector<float> corners_;     // 9 floats per slot: the triangle's corners a, b, c in leaf order
  std::vector<uint32_t> order_;    // slot -> triangle index in the mesh
  std::vector<uint32_t> slot_of_;  // triangle index -> slot
  int depth_ = 0;
};

// Surface area (sum of triangle areas, in double).
double surface_area(const TriangleMesh& mesh);

// The box of the vertices that triangles use (unreferenced vertices are not part of the surface).
Box3 surface_bounds(const TriangleMesh& mesh);

enum class SampleKind : uint8_t { face, edge, vertex };

struct SurfaceSample {
  Vec3d position;
  double weight;     // share of the RMS integral: 1 / (face samples) for face samples, 0 for the others
  SampleKind kind;
  uint32_t element;  // triangle index (face), edge ordinal in sorted unique-edge order, or vertex index
};

struct SampleCounts {
  uint64_t faces = 0, edges = 0, vertices = 0;
  uint64_t total() const { return faces + edges + vertices; }
};

inline constexpr uint64_t kMaxSamples = 10'000'000'000;  // per mesh; beyond, hours of work

// How `samples` points are spread over a mesh: vertices 5% (all referenced vertices when they are
// fewer, the rest going to faces), edges 15% (unique edges, in proportion to length), faces the rest
// (in proportion to area). Throws invalid_argument for samples outside [1, kMaxSamples] and
// unsupported for a mesh without triangles or with zero area.
SampleCounts plan_samples(const TriangleMesh& mesh, uint64_t samples);

// The samples compare_meshes takes on a mesh, materialized (for inspection and tests; compare_meshes
// generates them on the fly). Faces: systematic sampling along the cumulative area with a random start
// gives each triangle its share (floor or ceiling of samples x area fraction), then stratified points in
// the triangle; edges the same along the cumulative length; vertices every referenced vertex, or an
// evenly spread subset. Ordered faces, then edges, then vertices, each by element.
std::vector<SurfaceSample> sample_surface(const TriangleMesh& mesh, uint64_t samples, uint64_t seed);

struct CompareOptions {
  uint64_t samples = 1'000'000;  // per mesh, in [1, kMaxSamples]
  uint64_t seed = 1;
  // With N > 0, each side's report says where its squared distances lie (ErrorLocalization): the N
  // places holding the most of them. 0 (the default) skips that (and its 8 bytes per triangle).
  uint32_t regions = 0;
};

// Where one side's RMS comes from: the face samples' squared distances summed per triangle of the
// sampled mesh. `worst_0_1` and `worst_1`: the share of the sum that the 0.1% and the 1% of its
// triangles with the largest sums hold (at least one triangle each); a remesh that is uniformly off
// gives about 0.001 and 0.01, a local defect (a fold, a cut-off tip) much more. `regions`: cells of a
// grid of 1/64 of A's diagonal, by the sum of the triangles whose centroid lies in them, largest
// first: the sums' centroid-weighted centre and the cell's share.
struct ErrorRegion {
  Vec3d center;
  double share = 0;
};
struct ErrorLocalization {
  double worst_0_1 = 0, worst_1 = 0;
  std::vector<ErrorRegion> regions;
};

struct DistanceReport {
  double rms_ab = 0, rms_ba = 0;              // one-sided RMS: samples on A against B, on B against A
  double hausdorff_ab = 0, hausdorff_ba = 0;  // one-sided Hausdorff
  double rms_sym = 0, hausdorff_sym = 0;      // max of the one-sided values
  double diagonal_a = 0;                      // diagonal of surface_bounds(a)
  double psnr_rms = 0, psnr_hausdorff = 0;    // dB; +infinity when the symmetric distance is 0
  uint64_t samples_a = 0, samples_b = 0;      // samples taken on each mesh
  ErrorLocalization where_ab, where_ba;       // with CompareOptions::regions > 0: samples on A / on B
};

// Samples each mesh with options.samples points and measures them exactly against the other mesh.
// Throws like plan_samples.
DistanceReport compare_meshes(const TriangleMesh& a, const TriangleMesh& b, const CompareOptions& options = {});

}  // namespace ooc
