// A coarser copy of a patch's triangles for the remesher's fallback base (remesher.h): quadric-error
// edge collapses (OpenMesh's decimater) that never remove a locked vertex, never flip a triangle and
// never change the topology (the link condition), never leave a connected component with fewer than six
// vertices (a bead decimated to a tetrahedron is flat), down to about `target_vertices` vertices.
//
// Contracts: the result's triangles index the input's vertices (a subset of them: every locked vertex
// that a triangle used is still used); deterministic; std::nullopt when OpenMesh cannot hold the
// triangles as a 2-manifold (a non-manifold edge or vertex, a triangle in both orientations), in which
// case the caller keeps the input triangles.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "ooc/geometry.h"

namespace ooc::codec {

std::optional<std::vector<Triangle>> decimate_keeping(const std::vector<Vec3f>& positions, const std::vector<Triangle>& triangles,
                                                      const std::vector<uint8_t>& locked, size_t target_vertices);

}  // namespace ooc::codec
