// The triangles around each vertex of a triangle list, as compressed rows (CSR): the triangles of
// vertex v are list[first[v]] .. list[first[v + 1] - 1], in increasing order. Every corner counts, so a
// triangle that repeats a vertex appears in that vertex's row once per corner. The remesher, the
// patch surface and the partition's buckets walk fans with it.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "ooc/geometry.h"

namespace ooc {

struct VertexTriangles {
  std::vector<uint32_t> first, list;

  VertexTriangles() = default;
  // Every index in `triangles` must be below `vertices`.
  VertexTriangles(std::span<const Triangle> triangles, size_t vertices) : first(vertices + 1, 0), list(3 * triangles.size()) {
    for (const Triangle& t : triangles)
      for (uint32_t v : t) ++first[v + 1];
    for (size_t v = 0; v < vertices; ++v) first[v + 1] += first[v];
    std::vector<uint32_t> fill(first.begin(), first.end() - 1);
    for (size_t t = 0; t < triangles.size(); ++t)
      for (uint32_t v : triangles[t]) list[fill[v]++] = static_cast<uint32_t>(t);
  }

  std::span<const uint32_t> around(uint32_t v) const { return {list.data() + first[v], first[v + 1] - first[v]}; }
};

}  // namespace ooc
