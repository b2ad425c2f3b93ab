// Internal to the remesher: seeds, the geodesic Voronoi tessellation of a patch's vertices (multi-source
// Dijkstra over the edges, in a metric that shrinks where the curvature is high), farthest-point
// seeding and Lloyd's relaxation.
#pragma once

#include <cstdint>
#include <vector>

#include "codec/boundary_curve.h"
#include "codec/patch_surface.h"

namespace ooc::codec {

struct Seed {
  Vec3d position;
  uint32_t triangle = 0;  // foot triangle on the surface
  bool fixed = false;     // boundary samples and coarser-level vertices do not move
  bool boundary = false;  // a boundary sample: its region grows from the boundary vertices bound to it
};

// A boundary input vertex bound to the boundary seed nearest along its curve.
struct BoundaryBinding {
  uint32_t vertex;
  uint32_t seed;
  double distance;  // arc length to the seed's sample
};

// The work list of a label-correcting shortest-path search (Voronoi): buckets of a fixed key width,
// popped in bucket order; inside a bucket in no particular order (push order), which saves Dijkstra's
// sort. A search that pushes every vertex it improves still ends at the exact distances (the
// smallest sum of edge costs over all paths, bit for bit: a vertex improved inside the bucket being
// popped goes back into it and is popped again), so the result does not depend on the order. With a
// width near the typical edge cost, few vertices are popped twice. Keys below the bucket being popped
// go into it.
class BucketQueue {
 public:
  // Keys up to `largest` get their own buckets (larger ones share the last); `width` > 0.
  void reset(double width, double largest);
  bool empty() const { return size_ == 0; }
  void clear();
  void push(double key, uint32_t value);
  // An entry of the lowest bucket that holds any; not empty.
  std::pair<double, uint32_t> pop();
  // The lowest key the bucket of the last pop admits (every later pop's key is at least this).
  double bucket_floor() const { return double(current_) / inverse_width_; }

 private:
  using Entry = std::pair<double, uint32_t>;
  size_t bucket_of(double key) const;
  double inverse_width_ = 1;
  size_t limit_ = 2;  // buckets at most (the last holds every larger key)
  std::vector<std::vector<Entry>> buckets_;  // grown on demand
  size_t current_ = 0, next_ = 0;  // the bucket being popped and its next entry
  size_t size_ = 0;
  std::vector<size_t> used_;       // buckets that hold entries (cleared by clear())
};

class Voronoi {
 public:
  explicit Voronoi(const PatchSurface& surface, double curvature_weight);
  // Regions of `seeds`. Bound boundary vertices keep their seed (so that each boundary curve's vertices
  // go, in order, to its samples); every other vertex goes to the nearest seed in the metric.
  void compute(const std::vector<Seed>& seeds, const std::vector<BoundaryBinding>& bindings);
  // Adds one seed and updates only the vertices it wins (for farthest-point sampling).
  void add_seed(const Seed& seed, uint32_t index);

  // The region of a vertex (a seed index, UINT32_MAX when no seed reaches it) and its distance.
  uint32_t label(uint32_t v) const { return state_[v].label; }
  double distance(uint32_t v) const { return state_[v].dist; }
  std::vector<uint32_t> labels() const;
  double edge_cost(uint32_t edge_index) const { return cost_[edge_index]; }
  // The density that the metric implies at a vertex (the square of its stretch): centroids weigh it.
  double density(uint32_t v) const { return weight_[v] * weight_[v]; }

 private:
  void push_sources(const Seed& s, uint32_t index);
  void run();

  const PatchSurface& surface_;
  std::vector<double> weight_;  // per vertex
  std::vector<double> cost_;    // per directed edge (the rows of PatchSurface's neighbours)
  // One record per vertex, so that relaxing an edge touches one cache line of its far end.
  struct VertexState {
    double dist;
    uint32_t label;
    uint32_t frozen;
  };
  std::vector<VertexState> state_;
  BucketQueue heap_;
};

// Farthest-point sampling: adds `count` interior seeds to `seeds`, each at the vertex farthest (in the
// metric) from every seed so far.
void farthest_point_seeds(const PatchSurface& surface, Voronoi& voronoi, std::vector<Seed>& seeds,
                          const std::vector<BoundaryBinding>& bindings, uint32_t count);

// Tops up the seeds of every closed connected component of the surface (one with no boundary vertex)
// that holds fewer than `minimum`, each new one at the vertex of that component farthest from the seeds
// so far. A component far smaller than a base triangle (a loose bead or speck of a scan) gets a seed or
// none from farthest-point sampling over the whole patch, and a closed base needs four vertices at least.
// Returns how many were added; `voronoi` then holds the regions of all seeds.
uint32_t seed_small_closed_components(const PatchSurface& surface, Voronoi& voronoi, std::vector<Seed>& seeds,
                                      const std::vector<BoundaryBinding>& bindings, uint32_t minimum);

// Lloyd iterations on the movable seeds: each moves to the mass centroid of its region, projected onto
// the surface. Stops when the largest move is below `tolerance` or after `iterations`. Returns the
// iterations run and the last largest move. With `final_regions`, `voronoi` then holds the regions of
// the seeds where they ended (one more computation); without, those of the last iteration's start.
std::pair<int, double> lloyd(const PatchSurface& surface, Voronoi& voronoi, std::vector<Seed>& seeds,
                             const std::vector<BoundaryBinding>& bindings, int iterations, double tolerance,
                             bool final_regions = true);

// Binds every vertex of the curves to the nearest sample of the same curve (params = the samples'
// arc lengths on that curve; seed_of_sample = their seed indices).
void bind_curve(const BoundaryCurve& curve, const std::vector<double>& params, const std::vector<uint32_t>& seed_of_sample,
                std::vector<BoundaryBinding>& out);

}  // namespace ooc::codec
