#include "codec/detail_refit.h"

#include <algorithm>
#include <stdexcept>

namespace ooc::codec {

namespace {

// The decoded positions as a linear function of level k's normal details: J s is the change of every
// vertex up to `to_level` (3 floats per vertex: the changes are small and two iterations need no more)
// for normal-detail changes s, with the frames fixed.
// J: the inverse transform's level k (the update moves the coarse vertices by -weight x their new
// neighbours' world details, then the new vertices are predicted from them and add their own), then the
// finer levels' predictions (their details do not depend on s). J^T runs the same steps backwards.
class NormalDetailMap {
 public:
  NormalDetailMap(const ButterflyWavelet& wavelet, std::vector<Vec3d> normal, int k, int to_level)
      : wavelet_(wavelet), normal_(std::move(normal)), k_(k), to_level_(to_level), vertices_(wavelet.vertices_up_to(to_level)) {}

  size_t unknowns() const { return normal_.size(); }

  void apply(const std::vector<double>& s, std::vector<float>& dx) const {
    dx.assign(3 * size_t{vertices_}, 0.0f);
    const ButterflyWavelet::Level& L = wavelet_.tables(k_);
    for (size_t g = 0; g < L.update_vertex.size(); ++g) {
      Vec3d u{};
      for (uint32_t j = L.update_begin[g]; j < L.update_begin[g + 1]; ++j) u += normal_[L.update_odd[j]] * s[L.update_odd[j]];
      u = u * -L.update_weight[g];
      float* x = dx.data() + 3 * size_t{L.update_vertex[g]};
      x[0] += float(u.x), x[1] += float(u.y), x[2] += float(u.z);
    }
    for (size_t i = 0; i < L.odd.size(); ++i) predict(L, L.odd[i], dx, normal_[i] * s[i]);
    for (int level = k_ + 1; level <= to_level_; ++level) {
      const ButterflyWavelet::Level& F = wavelet_.tables(level);
      for (const ButterflyWavelet::Odd& o : F.odd) predict(F, o, dx, Vec3d{});
    }
  }

  // g = J^T r; r is used up.
  void apply_transpose(std::vector<float>& r, std::vector<double>& g) const {
    for (int level = to_level_; level > k_; --level) {
      const ButterflyWavelet::Level& F = wavelet_.tables(level);
      for (const ButterflyWavelet::Odd& o : F.odd) spread(F, o, r);
    }
    const ButterflyWavelet::Level& L = wavelet_.tables(k_);
    g.assign(normal_.size(), 0.0);
    for (size_t i = 0; i < L.odd.size(); ++i) {
      const float* x = r.data() + 3 * size_t{L.odd[i].vertex};
      g[i] = normal_[i].x * x[0] + normal_[i].y * x[1] + normal_[i].z * x[2];
      spread(L, L.odd[i], r);
    }
    for (size_t gi = 0; gi < L.update_vertex.size(); ++gi) {
      const float* x = r.data() + 3 * size_t{L.update_vertex[gi]};
      const Vec3d re{x[0], x[1], x[2]};
      for (uint32_t j = L.update_begin[gi]; j < L.update_begin[gi + 1]; ++j) g[L.update_odd[j]] -= L.update_weight[gi] * dot(normal_[L.update_odd[j]], re);
    }
  }

 private:
  static void predict(const ButterflyWavelet::Level& L, const ButterflyWavelet::Odd& o, std::vector<float>& x, const Vec3d& own) {
    const uint32_t* t = L.term_vertex.data() + o.first;
    const double* w = L.weights.data() + o.weights;
    float p[3] = {float(own.x), float(own.y), float(own.z)};
    for (uint32_t j = 0; j < o.count; ++j) {
      const float* y = x.data() + 3 * size_t{t[j]};
      const auto wj = static_cast<float>(w[j]);
      p[0] += wj * y[0], p[1] += wj * y[1], p[2] += wj * y[2];
    }
    std::copy(p, p + 3, x.data() + 3 * size_t{o.vertex});
  }
  // The transpose of predict(): the vertex's residual goes to its terms.
  static void spread(const ButterflyWavelet::Level& L, const ButterflyWavelet::Odd& o, std::vector<float>& r) {
    const uint32_t* t = L.term_vertex.data() + o.first;
    const double* w = L.weights.data() + o.weights;
    const float v[3] = {r[3 * size_t{o.vertex}], r[3 * size_t{o.vertex} + 1], r[3 * size_t{o.vertex} + 2]};
    for (uint32_t j = 0; j < o.count; ++j) {
      float* y = r.data() + 3 * size_t{t[j]};
      const auto wj = static_cast<float>(w[j]);
      y[0] += wj * v[0], y[1] += wj * v[1], y[2] += wj * v[2];
    }
  }

  const ButterflyWavelet& wavelet_;
  std::vector<Vec3d> normal_;  // per vertex of level k: its frame's normal, zero on a curve (not free)
  int k_, to_level_;
  uint32_t vertices_;
};

template <class T>
double squared_norm(const std::vector<T>& v) {
  double s = 0;
  for (T x : v) s += double(x) * double(x);
  return s;
}

}  // namespace

std::vector<double> refit_normal_details(const ButterflyWavelet& wavelet, const WaveletCoefficients& state, const std::vector<Vec3d>& target,
                                         int k, int to_level, int iterations) {
  // inverse() clamps its level; the overload below refuses levels out of range.
  return refit_normal_details(wavelet, wavelet.inverse(state, k - 1), state, target, k, to_level, iterations);
}

std::vector<double> refit_normal_details(const ButterflyWavelet& wavelet, const std::vector<Vec3d>& coarse, const WaveletCoefficients& state,
                                         const std::vector<Vec3d>& target, int k, int to_level, int iterations) {
  if (k < 1 || k > to_level || to_level > wavelet.levels()) throw std::invalid_argument("refit_normal_details: levels out of range");
  const uint32_t vertices = wavelet.vertices_up_to(to_level);
  if (target.size() < vertices) throw std::invalid_argument("refit_normal_details: too few target positions");
  if (coarse.size() != wavelet.vertices_up_to(k - 1) || state.details.size() < static_cast<size_t>(to_level))
    throw std::invalid_argument("refit_normal_details: coarse positions or details do not match the levels");
  // The decoded positions, and level k's frame normals from the coarse positions (as the decoder has them).
  std::vector<Vec3d> decoded = coarse, normal;
  wavelet.inverse_level(k, &state.details[static_cast<size_t>(k - 1)], decoded, &normal);
  for (int j = k + 1; j <= to_level; ++j) wavelet.inverse_level(j, &state.details[static_cast<size_t>(j - 1)], decoded);
  const NormalDetailMap J(wavelet, std::move(normal), k, to_level);

  // Conjugate gradients on J^T J s = J^T (target - decoded), from s = 0.
  std::vector<float> residual(3 * size_t{vertices}), j_direction;
  for (uint32_t v = 0; v < vertices; ++v) {
    const Vec3d d = target[v] - decoded[v];
    residual[3 * size_t{v}] = float(d.x), residual[3 * size_t{v} + 1] = float(d.y), residual[3 * size_t{v} + 2] = float(d.z);
  }
  std::vector<double> s(J.unknowns(), 0.0), gradient, direction, back;
  J.apply_transpose(residual, gradient);
  direction = gradient;
  double rs = squared_norm(gradient);
  const double rs0 = rs;
  for (int it = 0; it < iterations && rs > 1e-24 * rs0 && rs > 0; ++it) {
    J.apply(direction, j_direction);
    const double curvature = squared_norm(j_direction);
    if (!(curvature > 0)) break;
    const double alpha = rs / curvature;
    for (size_t i = 0; i < s.size(); ++i) s[i] += alpha * direction[i];
    J.apply_transpose(j_direction, back);
    for (size_t i = 0; i < s.size(); ++i) gradient[i] -= alpha * back[i];
    const double rs_next = squared_norm(gradient);
    const double beta = rs_next / rs;
    rs = rs_next;
    for (size_t i = 0; i < s.size(); ++i) direction[i] = gradient[i] + beta * direction[i];
  }
  return s;
}

}  // namespace ooc::codec
