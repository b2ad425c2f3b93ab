#include "codec/lloyd.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ooc::codec {

namespace {
constexpr uint32_t kNone = 0xffffffffu;
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

void BucketQueue::reset(double width, double largest) {
  inverse_width_ = 1.0 / width;
  limit_ = static_cast<size_t>(std::clamp(std::ceil(largest * inverse_width_) + 2, 2.0, double(1 << 20)));
  buckets_.assign(std::min<size_t>(limit_, 64), {});
  used_.clear();
  clear();
}

size_t BucketQueue::bucket_of(double key) const {
  const double b = key * inverse_width_;
  return b < double(limit_ - 1) ? static_cast<size_t>(b) : limit_ - 1;
}

void BucketQueue::clear() {
  for (size_t b : used_) buckets_[b].clear();
  used_.clear();
  current_ = next_ = 0;
  size_ = 0;
}

void BucketQueue::push(double key, uint32_t value) {
  ++size_;
  const size_t b = std::max(bucket_of(key), current_);
  if (b >= buckets_.size()) buckets_.resize(std::min(limit_, std::max(b + 1, 2 * buckets_.size())));
  if (buckets_[b].empty()) used_.push_back(b);
  buckets_[b].push_back({key, value});
}

std::pair<double, uint32_t> BucketQueue::pop() {
  // Entries pushed into the current bucket are appended and reached by the same index.
  while (next_ == buckets_[current_].size()) {
    ++current_;
    next_ = 0;
  }
  --size_;
  return buckets_[current_][next_++];
}

Voronoi::Voronoi(const PatchSurface& surface, double curvature_weight) : surface_(surface) {
  const uint32_t n = surface.vertex_count();
  weight_.resize(n);
  // Distances stretch where the surface bends (up to 4x): cells get smaller there, so seeds (and
  // vertices) gather where the curvature is high.
  for (uint32_t v = 0; v < n; ++v) weight_[v] = std::min(4.0, 1.0 + 4.0 * curvature_weight * surface.curvature(v));
  state_.assign(n, VertexState{kInf, kNone, 0});
  cost_.resize(n == 0 ? 0 : surface.neighbour_end(n - 1));
  for (uint32_t v = 0; v < n; ++v)
    for (uint32_t i = surface.neighbour_begin(v); i < surface.neighbour_end(v); ++i)
      cost_[i] = surface.edge_length(i) * 0.5 * (weight_[v] + weight_[surface.neighbour(i)]);
  // Buckets an average edge wide; no distance exceeds the sum of the edge costs (a path visits each
  // edge once, and the starting distances are shorter than a path along the boundary).
  double total = 0;
  for (double c : cost_) total += c;
  const double mean = cost_.empty() ? 0.0 : total / double(cost_.size());
  heap_.reset(mean > 0 ? mean : 1.0, total);
}

void Voronoi::push_sources(const Seed& s, uint32_t index) {
  const Triangle& t = surface_.triangles()[s.triangle];
  for (uint32_t v : t) {
    VertexState& sv = state_[v];
    if (sv.frozen) continue;
    const double d = length(surface_.position(v) - s.position) * weight_[v];
    if (d < sv.dist) {
      sv.dist = d;
      sv.label = index;
      heap_.push(d, v);
    }
  }
}

void Voronoi::run() {
  while (!heap_.empty()) {
    const auto [d, v] = heap_.pop();
    if (d > state_[v].dist) continue;  // stale entry
    const uint32_t label = state_[v].label;
    for (uint32_t i = surface_.neighbour_begin(v); i < surface_.neighbour_end(v); ++i) {
      const uint32_t w = surface_.neighbour(i);
      VertexState& sw = state_[w];
      if (sw.frozen) continue;
      const double nd = d + cost_[i];
      // Ties go to the smaller seed index: the result does not depend on the heap's order.
      if (nd < sw.dist || (nd == sw.dist && label < sw.label)) {
        sw.dist = nd;
        sw.label = label;
        heap_.push(nd, w);
      }
    }
  }
}

void Voronoi::compute(const std::vector<Seed>& seeds, const std::vector<BoundaryBinding>& bindings) {
  std::fill(state_.begin(), state_.end(), VertexState{kInf, kNone, 0});
  heap_.clear();
  for (const BoundaryBinding& b : bindings) {
    // A vertex bound twice (a corner between curves) keeps the nearer binding.
    VertexState& sb = state_[b.vertex];
    if (sb.frozen && sb.dist <= b.distance) continue;
    sb = {b.distance, b.seed, 1};
  }
  for (uint32_t v = 0; v < state_.size(); ++v)
    if (state_[v].frozen) heap_.push(state_[v].dist, v);
  for (uint32_t i = 0; i < seeds.size(); ++i)
    if (!seeds[i].boundary) push_sources(seeds[i], i);
  run();
}

std::vector<uint32_t> Voronoi::labels() const {
  std::vector<uint32_t> out(state_.size());
  for (size_t v = 0; v < state_.size(); ++v) out[v] = state_[v].label;
  return out;
}

void Voronoi::add_seed(const Seed& seed, uint32_t index) {
  heap_.clear();
  push_sources(seed, index);
  run();
}

void farthest_point_seeds(const PatchSurface& surface, Voronoi& voronoi, std::vector<Seed>& seeds,
                          const std::vector<BoundaryBinding>& bindings, uint32_t count) {
  if (seeds.empty() && count > 0 && surface.vertex_count() > 0) {
    // No boundary: start from vertex 0 (the order is the input's, so the result is deterministic).
    seeds.push_back({surface.position(0), surface.some_triangle(0), false});
    --count;
  }
  voronoi.compute(seeds, bindings);
  for (uint32_t k = 0; k < count; ++k) {
    uint32_t best = kNone;
    double best_d = -1;
    for (uint32_t v = 0; v < surface.vertex_count(); ++v)
      if (voronoi.distance(v) > best_d && surface.fan_begin(v) < surface.fan_end(v)) {
        best_d = voronoi.distance(v);
        best = v;
      }
    if (best == kNone || best_d <= 0) break;
    seeds.push_back({surface.position(best), surface.some_triangle(best), false});
    voronoi.add_seed(seeds.back(), static_cast<uint32_t>(seeds.size() - 1));
  }
}

uint32_t seed_small_closed_components(const PatchSurface& surface, Voronoi& voronoi, std::vector<Seed>& seeds,
                                      const std::vector<BoundaryBinding>& bindings, uint32_t minimum) {
  const uint32_t n = surface.vertex_count();
  // Components by flood fill over the vertex neighbours, numbered in the order of their first vertex.
  std::vector<uint32_t> component(n, kNone);
  std::vector<uint32_t> members;     // vertices grouped by component
  std::vector<uint32_t> first{0};    // per component + 1: its run in `members`
  std::vector<uint8_t> closed;       // per component
  for (uint32_t start = 0; start < n; ++start) {
    if (component[start] != kNone || surface.fan_begin(start) == surface.fan_end(start)) continue;
    const auto c = static_cast<uint32_t>(closed.size());
    bool boundary = false;
    component[start] = c;
    members.push_back(start);
    for (size_t i = first.back(); i < members.size(); ++i) {
      const uint32_t v = members[i];
      boundary |= surface.on_boundary(v);
      for (uint32_t e = surface.neighbour_begin(v); e < surface.neighbour_end(v); ++e) {
        const uint32_t w = surface.neighbour(e);
        if (component[w] == kNone) {
          component[w] = c;
          members.push_back(w);
        }
      }
    }
    first.push_back(static_cast<uint32_t>(members.size()));
    closed.push_back(boundary ? 0 : 1);
  }
  std::vector<uint32_t> count(closed.size(), 0);
  for (const Seed& s : seeds) {
    const uint32_t v = surface.triangles()[s.triangle][0];
    if (component[v] != kNone) ++count[component[v]];
  }
  uint32_t added = 0;
  bool computed = false;
  for (uint32_t c = 0; c < closed.size(); ++c) {
    if (!closed[c] || count[c] >= minimum) continue;
    if (!computed) {
      voronoi.compute(seeds, bindings);
      computed = true;
    }
    for (; count[c] < minimum; ++count[c]) {
      uint32_t best = kNone;
      double best_d = -1;
      for (uint32_t i = first[c]; i < first[c + 1]; ++i)
        if (voronoi.distance(members[i]) > best_d) {
          best_d = voronoi.distance(members[i]);
          best = members[i];
        }
      if (best == kNone || !(best_d > 0)) break;  // as many seeds as vertices already
      seeds.push_back({surface.position(best), surface.some_triangle(best), false});
      voronoi.add_seed(seeds.back(), static_cast<uint32_t>(seeds.size() - 1));
      ++added;
    }
  }
  return added;
}

std::pair<int, double> lloyd(const PatchSurface& surface, Voronoi& voronoi, std::vector<Seed>& seeds,
                             const std::vector<BoundaryBinding>& bindings, int iterations, double tolerance, bool final_regions) {
  const uint32_t n = surface.vertex_count();
  std::vector<Vec3d> sum(seeds.size());
  std::vector<double> mass(seeds.size());
  std::vector<uint32_t> nearest(seeds.size());
  std::vector<double> nearest_d(seeds.size());
  double max_move = 0;
  int it = 0;
  for (; it < iterations; ++it) {
    voronoi.compute(seeds, bindings);
    const std::vector<uint32_t> label = voronoi.labels();
    std::fill(sum.begin(), sum.end(), Vec3d{});
    std::fill(mass.begin(), mass.end(), 0.0);
    for (uint32_t v = 0; v < n; ++v) {
      if (label[v] == kNone) continue;
      const double m = surface.mass(v) * voronoi.density(v);
      sum[label[v]] += surface.position(v) * m;
      mass[label[v]] += m;
    }
    // The region vertex nearest to each centroid starts the projection.
    std::fill(nearest.begin(), nearest.end(), kNone);
    std::fill(nearest_d.begin(), nearest_d.end(), kInf);
    for (uint32_t v = 0; v < n; ++v) {
      const uint32_t r = label[v];
      if (r == kNone || seeds[r].fixed || !(mass[r] > 0)) continue;
      const double d = squared_length(surface.position(v) - sum[r] / mass[r]);
      if (d < nearest_d[r]) {
        nearest_d[r] = d;
        nearest[r] = v;
      }
    }
    max_move = 0;
    for (uint32_t s = 0; s < seeds.size(); ++s) {
      if (seeds[s].fixed || !(mass[s] > 0) || nearest[s] == kNone) continue;
      const Vec3d centroid = sum[s] / mass[s];
      const FootPoint f = surface.project(centroid, surface.some_triangle(nearest[s]));
      max_move = std::max(max_move, length(f.point - seeds[s].position));
      seeds[s].position = f.point;
      seeds[s].triangle = f.triangle;
    }
    if (max_move < tolerance) {
      ++it;
      break;
    }
  }
  if (final_regions) voronoi.compute(seeds, bindings);
  return {it, max_move};
}

void bind_curve(const BoundaryCurve& curve, const std::vector<double>& params, const std::vector<uint32_t>& seed_of_sample,
                std::vector<BoundaryBinding>& out) {
  const double total = curve.total();
  for (size_t i = 0; i < curve.points.size(); ++i) {
    const double s = curve.arc[i];
    // The nearest sample by arc length (circular for closed curves).
    auto it = std::lower_bound(params.begin(), params.end(), s);
    double best_d = kInf;
    uint32_t best = 0;
    auto consider = [&](size_t j) {
      double d = std::fabs(params[j] - s);
      if (curve.closed) d = std::min(d, total - d);
      if (d < best_d || (d == best_d && seed_of_sample[j] < best)) {
        best_d = d;
        best = seed_of_sample[j];
      }
    };
    const auto at = static_cast<size_t>(it - params.begin());
    if (at < params.size()) consider(at);
    if (at > 0) consider(at - 1);
    if (curve.closed) {
      consider(0);
      consider(params.size() - 1);
    }
    out.push_back({curve.local_vertices[i], best, best_d});
  }
}

}  // namespace ooc::codec
