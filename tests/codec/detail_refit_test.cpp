// The encoder's closed-loop refit (codec/detail_refit.h): the least squares themselves, and what they do
// to a coded tile.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "codec/detail_refit.h"
#include "codec/subdivision.h"
#include "codec/wavelet.h"

namespace ooc::test {
namespace {

// Half an octahedron (four triangles around the top, an open square below) subdivided three times, its
// vertices pushed onto a bumpy sphere: interior vertices and a boundary curve at every level.
struct Dome {
  codec::SemiRegularMesh mesh;
  std::vector<Vec3d> positions;
};

Dome dome(int levels) {
  codec::BaseTopology base;
  base.vertices = 5;
  base.triangles = {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}};
  base.corner = {0, 1, 0, 1, 0};
  for (uint64_t k : codec::boundary_edges(base.triangles)) base.curve_edges.push_back({k, 0});
  std::sort(base.curve_edges.begin(), base.curve_edges.end());
  Dome d;
  d.mesh = codec::subdivide(base, levels);
  const Vec3d corners[5] = {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}};
  std::vector<Vec3d> flat(d.mesh.parents.size());
  for (uint32_t v = 0; v < flat.size(); ++v)
    flat[v] = v < 5 ? corners[v] : (flat[d.mesh.parents[v][0]] + flat[d.mesh.parents[v][1]]) * 0.5;
  for (const Vec3d& p : flat) {
    const Vec3d u = normalized(p);
    d.positions.push_back(u * (1 + 0.08 * std::sin(5 * u.x) * std::cos(4 * u.y)));
  }
  return d;
}

TEST(DetailRefit, RecoversKnownChangesOfTheNormalDetails) {
  const int levels = 3;
  const Dome d = dome(levels);
  const codec::ButterflyWavelet wavelet(d.mesh);
  const codec::WaveletCoefficients c = wavelet.forward(d.positions);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> change(-0.01, 0.01);
  for (const auto& [k, to_level] : {std::pair{2, 3}, std::pair{3, 3}, std::pair{1, 2}}) {
    // The state: the finer levels' interior details zero (as the encoder takes a nearly empty level;
    // nonzero ones would turn with their frames, which the refit takes as fixed).
    codec::WaveletCoefficients state = c;
    for (int j = k + 1; j <= levels; ++j) {
      const uint32_t begin = d.mesh.level_end[static_cast<size_t>(j - 1)];
      auto& level = state.details[static_cast<size_t>(j - 1)];
      for (size_t i = 0; i < level.size(); ++i)
        if (d.mesh.curve[begin + i] < 0) level[i] = Vec3d{};
    }
    // Target: the surface with known changes of level k's interior normal details.
    const uint32_t first = d.mesh.level_end[static_cast<size_t>(k - 1)];
    std::vector<double> truth(state.details[static_cast<size_t>(k - 1)].size(), 0.0);
    codec::WaveletCoefficients changed = state;
    size_t interior = 0;
    for (size_t i = 0; i < truth.size(); ++i) {
      if (d.mesh.curve[first + i] >= 0) continue;
      ++interior;
      truth[i] = change(rng);
      changed.details[static_cast<size_t>(k - 1)][i].x += truth[i];
    }
    ASSERT_GT(interior, 0u);
    const std::vector<Vec3d> target = wavelet.inverse(changed, to_level);
    // Iterated to convergence: the changes come back to float precision (the map runs in floats).
    const std::vector<double> found = codec::refit_normal_details(wavelet, state, target, k, to_level, 200);
    ASSERT_EQ(found.size(), truth.size());
    for (size_t i = 0; i < truth.size(); ++i) {
      if (d.mesh.curve[first + i] >= 0) EXPECT_EQ(found[i], 0.0) << "level " << k << ": a curve vertex moved";  // seams stay as they are
      else EXPECT_NEAR(found[i], truth[i], 1e-7) << "level " << k << " to " << to_level << ", vertex " << i;
    }
    // Fewer iterations get part of the way, never farther from the target than no change.
    const std::vector<double> early = codec::refit_normal_details(wavelet, state, target, k, to_level, 2);
    auto distance = [&](const std::vector<double>& s) {
      codec::WaveletCoefficients x = state;
      for (size_t i = 0; i < s.size(); ++i) x.details[static_cast<size_t>(k - 1)][i].x += s[i];
      const std::vector<Vec3d> p = wavelet.inverse(x, to_level);
      double sum = 0;
      for (size_t v = 0; v < p.size(); ++v) sum += squared_length(p[v] - target[v]);
      return sum;
    };
    EXPECT_LT(distance(early), distance(std::vector<double>(truth.size(), 0.0)));
  }
}

TEST(DetailRefit, RefusesLevelsOutOfRange) {
  const Dome d = dome(2);
  const codec::ButterflyWavelet wavelet(d.mesh);
  const codec::WaveletCoefficients c = wavelet.forward(d.positions);
  EXPECT_THROW(codec::refit_normal_details(wavelet, c, d.positions, 0, 2), std::invalid_argument);
  EXPECT_THROW(codec::refit_normal_details(wavelet, c, d.positions, 2, 1), std::invalid_argument);
  EXPECT_THROW(codec::refit_normal_details(wavelet, c, d.positions, 1, 3), std::invalid_argument);
  EXPECT_THROW(codec::refit_normal_details(wavelet, c, std::vector<Vec3d>(3), 1, 2), std::invalid_argument);
}

}  // namespace
}  // namespace ooc::test
