// Closed-loop refit of a tile's details: the encoder's alone (the decoders and the format are unchanged).
//
// Open-loop coding quantizes each level's details as the forward transform gave them, against the
// unquantized coarser levels. The decoder predicts each level from the coarser levels as it decoded
// them, so their quantization error passes to every finer level untouched, and where the bit allocation
// leaves the finest levels almost empty, the decoded surface there is the butterfly surface of the
// last level coded, which the forward transform never fitted. refit_normal_details() chooses one level's
// interior normal details by linear least squares so that the surface the decoder will build comes
// nearest the remesher's positions: the coarser levels as they will decode, the finer ones as the
// caller expects them (zero where the allocation leaves a level nearly empty). The encoder then
// quantizes the refitted level and goes on to the next one with it (encode_tile(), tile_codec.h).
//
// Only the normal components of interior vertices move: curve (seam) vertices keep their details, so
// that both patches of a seam still decode them bitwise alike, and the tangential components, which the
// remesher's normal offsets make zero, stay as they are, so that they stay cheap.
//
// Contracts: pure and deterministic (a fixed number of conjugate-gradient iterations in a fixed order).
// The frames are the decoder's: from the coarser levels of `state`.
#pragma once

#include <vector>

#include "codec/wavelet.h"
#include "ooc/geometry.h"

namespace ooc::codec {

// Conjugate-gradient iterations: 2, 4, 12 and 24 gave the same rates and PSNR (within 0.05 dB) on bunny,
// armadillo and horse, 1 within 0.06 dB (BENCHMARKS.md); each costs two passes over the finer levels'
// stencils.
constexpr int kRefitIterations = 2;

// Changes of the normal details of the vertices level k adds (one per vertex, in level order; 0 for
// curve vertices) towards the least-squares minimum, over every vertex up to level `to_level` (k <=
// to_level <= wavelet.levels()), of the squared distance between the position the inverse transform of
// `state` (with those changes) gives it and `target`: `iterations` conjugate-gradient steps from no
// change (never farther from the target than no change; the minimum itself once they reach the number
// of unknowns). The frames are taken as fixed: exact when the finer levels' interior details are zero.
// `state` holds every level up to `to_level`; `target` at least as many positions as that level has
// vertices. Throws std::invalid_argument for levels out of range or short inputs.
std::vector<double> refit_normal_details(const ButterflyWavelet& wavelet, const WaveletCoefficients& state, const std::vector<Vec3d>& target,
                                         int k, int to_level, int iterations = kRefitIterations);
// The same from `coarse`, the positions of levels 0 .. k - 1 as wavelet.inverse(state, k - 1) gives them
// (an encoder that refits level after level keeps them, and saves that inverse).
std::vector<double> refit_normal_details(const ButterflyWavelet& wavelet, const std::vector<Vec3d>& coarse, const WaveletCoefficients& state,
                                         const std::vector<Vec3d>& target, int k, int to_level, int iterations = kRefitIterations);

}  // namespace ooc::codec
