// The boundary of a patch as polylines (seams shared with a neighbour, or the input's own boundary),
// and the rule that places the remeshed vertices on them at every level from the polyline alone, so
// that the two patches of a seam produce bit-identical seam vertices.
//
// Rule: a curve gets n = max(1, round(L / target)) base segments (3 for a closed curve at least) of
// equal arc length, L its length with the zigzag smoothed away (smoothed_length); a "raw" curve keeps
// every polyline vertex instead. Each level
// splits every segment at its arc-length midpoint. A point at arc length s lies on the polyline
// (linear interpolation of its two vertices), so every seam vertex is on the input surface.
// Both sides call this with the same polyline (the seam's canonical vertex order, positions from the
// canonical vertices) and the same target, and compute the same doubles in the same order.
#pragma once

#include <cstdint>
#include <vector>

#include "ooc/geometry.h"

namespace ooc::codec {

struct BoundaryCurve {
  std::vector<Vec3d> points;            // polyline vertices; a closed curve does not repeat the first
  std::vector<uint32_t> local_vertices; // the patch vertex of each point
  bool closed = false;
  bool raw = false;                     // keep every vertex (next to a patch kept as input triangles)
  uint64_t key = 0;                     // stable identity (seam id), for deterministic ordering
  std::vector<double> arc;              // arc length at each point; arc.back() = total (closed: one more)
  static constexpr int kSmoothingRounds = 2;

  // Sets `arc` from `points`.
  void measure();
  double total() const { return arc.empty() ? 0 : arc.back(); }
  // The length of the curve's shape rather than of its polyline: a seam is a chain of input edges that
  // zigzags across the surface (igea's are about 1.4 times as long as their smoothed polylines), so its
  // arc length would space the seam's vertices more densely than the target edge. Two rounds of
  // averaging each point with its neighbours' midpoint (the ends of an open curve stay), then the length.
  double smoothed_length() const;
  // Arc-length parameters of the base vertices: ascending; open curves include 0 and total().
  std::vector<double> base_params(double target_edge) const;
  // The point at arc length s (closed curves: s in [0, total)), and the polyline segment it lies on.
  Vec3d point_at(double s, uint32_t* segment = nullptr) const;
  // The arc-length middle of the curve piece between parameters a and b (the piece shorter than half a
  // closed curve, so the wrap piece of a closed curve is recognised). Symmetric in a and b, bit for bit.
  double midpoint(double a, double b) const;
};

}  // namespace ooc::codec
