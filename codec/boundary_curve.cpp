#include "codec/boundary_curve.h"

#include <algorithm>
#include <cmath>

namespace ooc::codec {

void BoundaryCurve::measure() {
  arc.assign(points.size() + (closed ? 1 : 0), 0.0);
  for (size_t i = 1; i < points.size(); ++i) arc[i] = arc[i - 1] + length(points[i] - points[i - 1]);
  if (closed && !points.empty()) arc[points.size()] = arc[points.size() - 1] + length(points.front() - points.back());
}

double BoundaryCurve::smoothed_length() const {
  const size_t n = points.size();
  if (n < 3) return total();
  // Each round moves every point (open curves: but the ends) halfway to its neighbours' midpoint.
  std::vector<Vec3d> p(points), next(points);
  for (int round = 0; round < kSmoothingRounds; ++round) {
    for (size_t i = 0; i < n; ++i) {
      if (!closed && (i == 0 || i + 1 == n)) continue;
      next[i] = p[i] * 0.5 + (p[(i + n - 1) % n] + p[(i + 1) % n]) * 0.25;
    }
    p.swap(next);
  }
  double s = 0;
  for (size_t i = 1; i < n; ++i) s += length(p[i] - p[i - 1]);
  if (closed) s += length(p.front() - p.back());
  return s;
}

std::vector<double> BoundaryCurve::base_params(double target_edge) const {
  std::vector<double> params;
  const double s = total();
  if (raw) {
    // Every polyline vertex (closed curves do not repeat the first).
    params.assign(arc.begin(), arc.begin() + static_cast<std::ptrdiff_t>(points.size()));
    if (!closed) params.push_back(s);
    if (!closed && params.size() >= 2 && params[params.size() - 2] == s) params.pop_back();
    return params;
  }
  const double span = smoothed_length();
  const long wanted = target_edge > 0 && std::isfinite(span / target_edge) ? std::lround(span / target_edge) : 1;
  const long n = std::max<long>(closed ? 3 : 1, wanted);
  for (long i = 0; i < n; ++i) params.push_back(s * double(i) / double(n));
  if (!closed) params.push_back(s);
  return params;
}

Vec3d BoundaryCurve::point_at(double s, uint32_t* segment) const {
  const size_t n = points.size();
  if (n == 0) return {};
  if (closed && s >= total()) s -= total();
  if (n == 1) {
    if (segment) *segment = 0;
    return points[0];
  }
  // The segment [arc[i], arc[i+1]] that holds s (the wrap segment of a closed curve is the last).
  const size_t segments = closed ? n : n - 1;
  auto it = std::upper_bound(arc.begin(), arc.begin() + static_cast<std::ptrdiff_t>(segments), s);
  size_t i = it == arc.begin() ? 0 : static_cast<size_t>(it - arc.begin()) - 1;
  i = std::min(i, segments - 1);
  const Vec3d& a = points[i];
  const Vec3d& b = points[(i + 1) % n];
  const double len = arc[i + 1] - arc[i];
  const double t = len > 0 ? std::clamp((s - arc[i]) / len, 0.0, 1.0) : 0.0;
  if (segment) *segment = static_cast<uint32_t>(i);
  // Exact at the ends: a parameter equal to a vertex's arc length gives that vertex bit for bit.
  if (t == 0) return a;
  if (t == 1) return b;
  return a + (b - a) * t;
}

double BoundaryCurve::midpoint(double a, double b) const {
  const double lo = std::min(a, b), hi = std::max(a, b);
  const double s = total();
  if (!closed || hi - lo <= 0.5 * s) return 0.5 * (lo + hi);
  const double m = 0.5 * ((lo + hi) + s);  // across the start of the closed curve
  return m >= s ? m - s : m;
}

}  // namespace ooc::codec
