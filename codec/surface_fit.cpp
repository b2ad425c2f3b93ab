#include "codec/surface_fit.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace ooc::codec {

namespace {

constexpr int kFittedLevels = 2;      // the finest alone: 0.2 dB less (armadillo, bunny); three: 0.1 more
constexpr int kIterations = 4;        // as good as 30 on the public meshes
constexpr double kRidge = 1e-3;       // relative to each vertex's diagonal
constexpr double kFoldDistance = 0.5;  // finest edges
constexpr double kLargestOffset = 0.5;  // finest edges

enum : uint8_t { kFixed, kFree, kHeld };

// One midpoint sample: the edge's ends, its weight (a third of the areas beside it), the residual's
// components along the ends' normals, and the cosine between those normals.
struct Sample {
  uint32_t a, b;
  double weight = 0;
  double along_a = 0, along_b = 0, cosine = 0;
};

}  // namespace

SurfaceFitStats fit_to_surface(const PatchSurface& surface, const std::vector<uint32_t>& foot, double finest_edge, const ButterflyWavelet& wavelet,
                               SemiRegularMesh& mesh) {
  SurfaceFitStats stats;
  if (!mesh.hierarchy.empty() || mesh.levels < 1 || mesh.faces.empty() || foot.size() != mesh.positions.size() || !(finest_edge > 0) ||
      surface.triangle_count() == 0)
    return stats;
  std::vector<Vec3d> x(mesh.positions.begin(), mesh.positions.end());
  const size_t n = x.size();
  std::vector<Vec3d> normal(n);
  std::vector<uint8_t> state(n, kFixed);
  for (int k = std::max(1, wavelet.levels() - kFittedLevels + 1); k <= wavelet.levels(); ++k)
    tbb::parallel_for(tbb::blocked_range<size_t>(0, wavelet.added(k), 1024), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t i = r.begin(); i != r.end(); ++i) {
        const auto pr = wavelet.prediction(k, i, x);
        if (pr.curve) continue;
        normal[pr.vertex] = pr.frame[0];
        state[pr.vertex] = kFree;
      }
    });

  // The finest edges, each once. Every one has an end that the finest level adds (1:4 subdivision):
  // the two halves of the edge a vertex splits come first (2 per added vertex, toward its parents),
  // then the edges between added vertices, each of which lies in the one triangle of added vertices
  // inside a coarser triangle; an added vertex has at most four added neighbours.
  const std::vector<Triangle>& triangles = mesh.faces.back();
  const uint32_t first_added = mesh.level_end[static_cast<size_t>(mesh.levels) - 1];
  const uint32_t added = static_cast<uint32_t>(n) - first_added;
  std::vector<Sample> samples;
  samples.reserve(size_t{3} * added + 16);
  for (uint32_t m = first_added; m < n; ++m) {
    samples.push_back({mesh.parents[m][0], m});
    samples.push_back({mesh.parents[m][1], m});
  }
  constexpr int kSlots = 4;
  std::vector<std::array<uint32_t, 2 * kSlots>> between(added);  // per added vertex: (larger neighbour, sample) pairs
  std::vector<uint8_t> slots(added, 0);
  auto is_added = [&](uint32_t v) { return v >= first_added; };
  auto find_between = [&](uint32_t p, uint32_t q) -> uint32_t {
    const uint32_t lo = std::min(p, q) - first_added, hi = std::max(p, q);
    for (int s = 0; s < slots[lo]; ++s)
      if (between[lo][2 * s] == hi) return between[lo][2 * s + 1];
    return UINT32_MAX;
  };
  for (const Triangle& t : triangles) {
    if (!is_added(t[0]) || !is_added(t[1]) || !is_added(t[2])) continue;
    for (int e = 0; e < 3; ++e) {
      const uint32_t p = t[e], q = t[(e + 1) % 3];
      if (find_between(p, q) != UINT32_MAX) continue;
      const uint32_t lo = std::min(p, q) - first_added;
      if (slots[lo] == kSlots) return stats;  // not a 1:4 subdivision's finest level
      between[lo][2 * slots[lo]] = std::max(p, q);
      between[lo][2 * slots[lo] + 1] = static_cast<uint32_t>(samples.size());
      ++slots[lo];
      samples.push_back({std::min(p, q), std::max(p, q)});
    }
  }
  // Each sample weighs a third of the areas of the triangles beside it.
  for (const Triangle& t : triangles) {
    const double third = length(cross(x[t[1]] - x[t[0]], x[t[2]] - x[t[0]])) / 6;
    for (int e = 0; e < 3; ++e) {
      const uint32_t p = t[e], q = t[(e + 1) % 3];
      uint32_t i = UINT32_MAX;
      if (is_added(p) && is_added(q)) {
        i = find_between(p, q);
      } else if (is_added(p) != is_added(q)) {
        const uint32_t m = is_added(p) ? p : q, parent = is_added(p) ? q : p;
        if (mesh.parents[m][0] == parent) i = 2 * (m - first_added);
        else if (mesh.parents[m][1] == parent) i = 2 * (m - first_added) + 1;
      }
      if (i == UINT32_MAX) return stats;  // not a 1:4 subdivision's finest level
      samples[i].weight += third;
    }
  }

  // Each midpoint's residual to its closest point on the surface, from the foot of an end.
  const double fold2 = kFoldDistance * kFoldDistance * finest_edge * finest_edge;
  std::vector<uint8_t> fold(samples.size(), 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, samples.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i) {
      Sample& s = samples[i];
      if (state[s.a] != kFree && state[s.b] != kFree) continue;
      const Vec3d mid = (x[s.a] + x[s.b]) * 0.5;
      const FootPoint f = surface.project(mid, foot[s.a], foot[s.b]);
      const Vec3d residual = f.point - mid;
      if (squared_length(residual) > fold2) {
        fold[i] = 1;
        continue;
      }
      s.along_a = dot(normal[s.a], residual);
      s.along_b = dot(normal[s.b], residual);
      s.cosine = dot(normal[s.a], normal[s.b]);
    }
  });
  for (size_t i = 0; i < samples.size(); ++i)
    if (fold[i])
      for (uint32_t v : {samples[i].a, samples[i].b})
        if (state[v] == kFree) state[v] = kHeld;

  // The normal equations: an offset o moves a midpoint by (o_a n_a + o_b n_b) / 2.
  std::vector<double> rhs(n, 0.0), diagonal(n, 0.0);
  auto is_free = [&](uint32_t v) { return state[v] == kFree; };
  for (size_t i = 0; i < samples.size(); ++i) {
    const Sample& s = samples[i];
    if (fold[i]) continue;
    if (is_free(s.a)) rhs[s.a] += 0.5 * s.weight * s.along_a, diagonal[s.a] += 0.25 * s.weight;
    if (is_free(s.b)) rhs[s.b] += 0.5 * s.weight * s.along_b, diagonal[s.b] += 0.25 * s.weight;
  }
  for (size_t v = 0; v < n; ++v)
    if (is_free(static_cast<uint32_t>(v)) && !(diagonal[v] > 0)) state[v] = kHeld;
  auto apply = [&](const std::vector<double>& in, std::vector<double>& out) {
    std::fill(out.begin(), out.end(), 0.0);
    for (size_t i = 0; i < samples.size(); ++i) {
      const Sample& s = samples[i];
      if (fold[i]) continue;
      const double oa = is_free(s.a) ? in[s.a] : 0.0, ob = is_free(s.b) ? in[s.b] : 0.0;
      const double q = 0.25 * s.weight;
      if (is_free(s.a)) out[s.a] += q * (oa + s.cosine * ob);
      if (is_free(s.b)) out[s.b] += q * (ob + s.cosine * oa);
    }
    for (size_t v = 0; v < n; ++v) out[v] = is_free(static_cast<uint32_t>(v)) ? out[v] + kRidge * diagonal[v] * in[v] : 0.0;
  };

  // Conjugate gradients from zero.
  std::vector<double> offset(n, 0.0), residual(n), direction(n), image(n);
  for (size_t v = 0; v < n; ++v) residual[v] = is_free(static_cast<uint32_t>(v)) ? rhs[v] : 0.0;
  direction = residual;
  double rr = 0;
  for (double r : residual) rr += r * r;
  for (int it = 0; it < kIterations && rr > 0; ++it) {
    apply(direction, image);
    double curvature = 0;
    for (size_t v = 0; v < n; ++v) curvature += direction[v] * image[v];
    if (!(curvature > 0)) break;
    const double alpha = rr / curvature;
    double next = 0;
    for (size_t v = 0; v < n; ++v) {
      offset[v] += alpha * direction[v];
      residual[v] -= alpha * image[v];
      next += residual[v] * residual[v];
    }
    const double beta = next / rr;
    rr = next;
    for (size_t v = 0; v < n; ++v) direction[v] = residual[v] + beta * direction[v];
  }

  const double largest = kLargestOffset * finest_edge;
  for (size_t v = 0; v < n; ++v) {
    if (state[v] == kHeld) ++stats.held;
    if (!is_free(static_cast<uint32_t>(v)) || offset[v] == 0) continue;
    mesh.positions[v] = Vec3f(x[v] + normal[v] * std::clamp(offset[v], -largest, largest));
    ++stats.moved;
  }
  return stats;
}

}  // namespace ooc::codec
