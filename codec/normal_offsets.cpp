#include "codec/normal_offsets.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>

#include "codec/wavelet.h"
#include "ooc/surface_distance.h"

namespace ooc::codec {

namespace {

// Alternate projections between the line and the surface: at most this many, and done when the line
// crosses the foot's triangle or the surface point is this close to the line (in finest edges). Where
// the line crosses the surface at a small angle to its normal (nearly everywhere) one or two steps do.
constexpr int kLineSteps = 8;
constexpr double kConverged = 1e-4;
// The meeting point counts when it is this close to the line (in finest edges).
constexpr double kOnLine = 0.01;
// A walk's foot farther than this from the point (in finest edges) is checked against the whole patch.
constexpr double kWalkReach = 0.25;
// A finest triangle whose placed area is under this share of its relaxed area has collapsed.
constexpr double kCollapsedArea = 0.001;

}  // namespace

NormalOffsetStats place_on_normals(const PatchSurface& surface, const std::vector<uint32_t>& foot, double finest_edge, const ButterflyWavelet& wavelet,
                                   SemiRegularMesh& mesh, std::vector<uint32_t>* placed_foot) {
  NormalOffsetStats stats;
  if (!mesh.hierarchy.empty() || mesh.levels < 1 || foot.size() != mesh.positions.size() || !(finest_edge > 0)) return stats;
  const TriangleBvh& tree = surface.tree();
  const std::vector<Vec3d> relaxed(mesh.positions.begin(), mesh.positions.end());
  std::vector<Vec3d> x = relaxed;
  if (placed_foot) *placed_foot = foot;
  enum : uint8_t { kStayed, kPlaced, kCarried };
  std::vector<uint8_t> state(x.size(), kStayed);  // written per vertex in the parallel loops
  for (int k = 1; k <= wavelet.levels(); ++k) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, wavelet.added(k), 256), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t i = r.begin(); i != r.end(); ++i) {
        // From the coarser levels as placed so far, and as relaxed (the vertex's old offset).
        const auto now = wavelet.prediction(k, i, x);
        if (now.curve) continue;
        const auto before = wavelet.prediction(k, i, relaxed);
        const uint32_t v = now.vertex;
        const Vec3d& n = now.frame[0];
        const Vec3d origin = now.point;
        // The old normal offset along the new normal: the vertex as if it moved with its parents.
        const Vec3d carried_point = origin + n * dot(relaxed[v] - before.point, before.frame[0]);
        // Its foot by a walk from the old foot, or by the tree where the walk ends far from it: in tight
        // folds (laurana's ears) a walk stops on the fold it starts from (-3 dB there). The line steps
        // after it are short.
        FootPoint start = surface.project(carried_point, foot[v]);
        if (start.distance2 > kWalkReach * kWalkReach * finest_edge * finest_edge) {
          const ClosestHit nearest = tree.closest(carried_point, start.triangle);
          start = {nearest.triangle, nearest.point, nearest.distance2};
        }
        FootPoint at = start;
        double off_line = INFINITY;
        for (int step = 0;; ++step) {
          // Where the line crosses the foot's triangle it meets the surface: no further step.
          if (Vec3d crossing; surface.line_crossing(at.triangle, origin, n, crossing)) {
            at.point = crossing;
            off_line = 0;
            break;
          }
          const Vec3d on_line = origin + n * dot(at.point - origin, n);
          off_line = length(at.point - on_line);
          if (off_line < kConverged * finest_edge || step == kLineSteps) break;
          at = surface.project(on_line, at.triangle);
        }
        if (off_line < kOnLine * finest_edge) {
          x[v] = at.point;
          if (placed_foot) (*placed_foot)[v] = at.triangle;
          state[v] = kPlaced;
        } else {
          x[v] = start.point;
          if (placed_foot) (*placed_foot)[v] = start.triangle;
          state[v] = kCarried;
        }
      }
    });
  }
  // Lines can meet the surface on one crease line (the valley of a triangle wave) for all three corners
  // of a finest triangle: a zero-area triangle. Its corners of the finest level, which nothing is
  // predicted from, go back to their relaxed positions (every finest triangle has two or three; the
  // relaxed triangle's area is its measure, since placing may also undo a relaxed triangle's flip).
  const uint32_t finest_from = mesh.level_end[static_cast<size_t>(mesh.levels) - 1];
  std::vector<uint8_t> restore(x.size(), 0);
  for (const Triangle& t : mesh.faces.back()) {
    const Vec3d was = cross(relaxed[t[1]] - relaxed[t[0]], relaxed[t[2]] - relaxed[t[0]]);
    const Vec3d now = cross(x[t[1]] - x[t[0]], x[t[2]] - x[t[0]]);
    if (dot(now, now) > kCollapsedArea * kCollapsedArea * dot(was, was)) continue;
    for (uint32_t v : t)
      if (v >= finest_from) restore[v] = 1;
  }
  for (size_t v = finest_from; v < x.size(); ++v)
    if (restore[v] && state[v] != kStayed) {
      x[v] = relaxed[v];
      if (placed_foot) (*placed_foot)[v] = foot[v];
      ++stats.restored;
      state[v] = kStayed;
    }
  for (size_t v = 0; v < x.size(); ++v) {
    mesh.positions[v] = Vec3f(x[v]);
    stats.placed += state[v] == kPlaced;
    stats.carried += state[v] == kCarried;
  }
  return stats;
}

}  // namespace ooc::codec
