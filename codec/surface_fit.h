// Surface fit: the finest levels of a uniform semi-regular mesh moved off the input surface, each
// interior vertex along the normal of its prediction, so that the piecewise-linear mesh comes nearest
// the surface in the mean square. Vertices on the surface leave the triangles between them inside a
// convex bump and outside a concave one (the chord's sagitta); the fit spreads that error to both
// sides, which the coder then pays for at the finest levels only. Level-4 PSNR against the input:
// +0.9 (horse) to +2.6 dB on the public meshes (BENCHMARKS.md, "The surface fit").
//
// The error is integrated over the finest triangles by the edge-midpoint rule (exact for quadratics:
// each triangle's area over three at each of its edges' midpoints), each midpoint's closest surface
// point found by a walk from an end's foot. The offsets minimize the squared distances of the
// midpoints to their closest points with the closest points held (one Gauss-Newton step), plus a
// small ridge; conjugate gradients on the normal equations, whose matrix is a mass matrix (well
// conditioned: a few iterations do). A midpoint farther than half a finest edge from the surface is a
// fold or a bridge, not a sagitta: its ends do not move. No vertex moves by more than half a finest
// edge.
//
// Contracts: `foot` gives, per vertex of `mesh`, an input triangle near it (the remesher's feet);
// `wavelet` is ButterflyWavelet(mesh) (topology only: built once for this and the normal offsets).
// Only vertices of the two finest levels that are not on a curve move (the seam rule places those,
// and both neighbours must agree), each along its prediction's normal, so the tangential details that
// normal offsets removed stay removed. Deterministic and independent of the thread count. A mesh with
// a hierarchy (adaptive) or without levels is left alone.
#pragma once

#include <cstdint>
#include <vector>

#include "codec/patch_surface.h"
#include "codec/remesher.h"
#include "codec/wavelet.h"

namespace ooc::codec {

struct SurfaceFitStats {
  uint32_t moved = 0;  // vertices given an offset
  uint32_t held = 0;   // vertices of the fitted levels held at a fold or bridge
};

SurfaceFitStats fit_to_surface(const PatchSurface& surface, const std::vector<uint32_t>& foot, double finest_edge, const ButterflyWavelet& wavelet,
                               SemiRegularMesh& mesh);

}  // namespace ooc::codec
