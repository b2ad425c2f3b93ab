// The deadzone scalar quantizer of the wavelet coefficients and the base lattice, and the step grid.
//
// q = sign(x) floor(|x| / step + kRounding): a rounding offset below 1/2 would widen the zero bin (the
// deadzone) beyond one step. Measured on the public meshes at equal rate, it does not pay here: the
// context coder makes zeros cheap already, and 0.375 (the first choice) cost 0.3-1.2 dB against 0.5
// at equal rate, 0.45 about half of that (BENCHMARKS.md, "The quantizer"). Reconstruction: sign(q) (|q| - kBias) step, a little
// towards zero, where most of a bin's mass lies (decoder side; the rounding is the encoder's alone).
// Both are odd functions, exactly: -x quantizes to -q and -q reconstructs to the exact negation (the
// two sides of a seam may see a coefficient's sign flipped, and must still reconstruct the same point).
// The lattice vector quantizer (an option, ooc-build --quantizer lattice): the three components of an
// interior detail, each divided by its subband's step times kLatticeScale, go to the nearest point of
// the body-centred cubic lattice Z^3 u (Z^3 + (1/2, 1/2, 1/2)), the best lattice quantizer in three
// dimensions (normalised second moment 0.0785 against 0.0833 for Z^3, a granular gain of 0.26 dB).
// kLatticeScale = 2^(1/3) makes its cells as large as the scalar quantizer's (the BCC cell is half a
// unit cube), so the same steps give about the same rate. A lattice point is kept doubled, 2 x its
// coordinates: three even integers (the Z^3 coset) or three odd ones (the shifted coset). Both
// functions are odd except for a zero component (+0 and -0 both take the positive half-integer), so
// the lattice quantizer is for interior vertices only: seam vertices, which the two sides of a seam
// may see with two components negated, keep the scalar quantizer.
// Steps lie on the grid reference * 2^(m/8), computed exactly (an 8-entry table and ldexp) so that
// every decoder derives bit-identical steps.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>

namespace ooc::codec {

constexpr double kRounding = 0.5;
constexpr double kBias = 0.0625;

inline int32_t quantize(double x, double step) {
  const double a = std::fabs(x) / step + kRounding;
  const int32_t q = a >= double(1 << 30) ? (1 << 30) : static_cast<int32_t>(a);
  return x < 0 ? -q : q;
}

inline double dequantize(int32_t q, double step) {
  if (q == 0) return 0.0;
  const double m = (std::abs(static_cast<double>(q)) - kBias) * step;
  return q < 0 ? -m : m;
}

constexpr double kLatticeScale = 1.2599210498948731648;       // 2^(1/3)
constexpr double kHalfLatticeScale = 0.62996052494743658238;  // 2^(1/3) / 2: a doubled coordinate's unit

// The nearest BCC point to (x[c] / (step[c] kLatticeScale)), doubled; ties go to the Z^3 coset.
inline std::array<int32_t, 3> lattice_quantize(const double x[3], const double step[3]) {
  std::array<int32_t, 3> whole{}, half{};
  double whole_error = 0, half_error = 0;
  for (int c = 0; c < 3; ++c) {
    const double y = std::fabs(x[c]) / (step[c] * kLatticeScale);
    const double limit = double(1 << 29);
    const double r = std::min(std::floor(y + 0.5), limit);         // nearest integer
    const double h = std::min(std::floor(y), limit - 1) + 0.5;    // nearest half-integer
    whole_error += (y - r) * (y - r);
    half_error += (y - h) * (y - h);
    const bool negative = x[c] < 0;
    whole[static_cast<size_t>(c)] = (negative ? -2 : 2) * static_cast<int32_t>(r);
    half[static_cast<size_t>(c)] = (negative ? -1 : 1) * static_cast<int32_t>(2 * h);
  }
  return half_error < whole_error ? half : whole;
}

// A doubled lattice coordinate back to a component.
inline double lattice_dequantize(int32_t doubled, double step) { return double(doubled) * kHalfLatticeScale * step; }

// A detail's three components from its quantized values; step[c] = 0 marks a dropped component (0).
// `lattice_model`: an interior vertex of a model coded with the lattice quantizer, whose values are a
// doubled lattice point when all three components are coded (scalar values otherwise). Every C++
// decoder goes through here, so that they agree on which vertices are lattice points.
inline std::array<double, 3> dequantize_detail(const std::array<int32_t, 3>& q, const double step[3], bool lattice_model) {
  const bool lattice = lattice_model && step[0] != 0 && step[1] != 0 && step[2] != 0;
  std::array<double, 3> x{};
  for (size_t c = 0; c < 3; ++c)
    if (step[c] != 0) x[c] = lattice ? lattice_dequantize(q[c], step[c]) : dequantize(q[c], step[c]);
  return x;
}

// 2^(m/8) for any integer m, bit-exact on every platform.
inline double eighth_octave(int m) {
  static constexpr double kFraction[8] = {1.0,
                                          1.0905077326652577,
                                          1.1892071150027210,
                                          1.2968395546510096,
                                          1.4142135623730951,
                                          1.5422108254079407,
                                          1.6817928305074290,
                                          1.8340080864093424};
  const int whole = m >= 0 ? m / 8 : -((-m + 7) / 8);
  return std::ldexp(kFraction[m - whole * 8], whole);
}

}  // namespace ooc::codec
