// Rows grouped by key (compressed rows, CSR) and the triangles around each vertex of a triangle list
// in them: the triangles of vertex v are list[first[v]] .. list[first[v + 1] - 1], in increasing order.
// Every corner counts, so a triangle that repeats a vertex appears in that vertex's row once per corner.
// The remesher, the patch surface and the partition's buckets walk fans with it.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "ooc/geometry.h"

namespace ooc {

// A stable counting sort into rows: `pairs(emit)` calls emit(key, item) for every pair, keys below
// `keys`, the same pairs in the same order each time it is called (twice: to count, then to fill). Row k
// is list[first[k]] .. list[first[k + 1] - 1], its items in the order they were emitted. The vectors are
// the caller's, so that scratch kept across calls keeps its memory.
template <class Pairs>
void group_into_rows(size_t keys, Pairs&& pairs, std::vector<uint32_t>& first, std::vector<uint32_t>& list) {
  first.assign(keys + 1, 0);
  pairs([&](uint32_t key, uint32_t) { ++first[size_t{key} + 1]; });
  for (size_t k = 0; k < keys; ++k) first[k + 1] += first[k];
  list.resize(first[keys]);
  // Fill through the row starts moved one row down (first[k] ends row k - 1), then restored.
  pairs([&](uint32_t key, uint32_t item) { list[first[key]++] = item; });
  for (size_t k = keys; k > 0; --k) first[k] = first[k - 1];
  first[0] = 0;
}

struct VertexTriangles {
  std::vector<uint32_t> first, list;

  VertexTriangles() = default;
  // Every index in `triangles` must be below `vertices`.
  VertexTriangles(std::span<const Triangle> triangles, size_t vertices) {
    group_into_rows(vertices, [&](auto&& emit) {
      for (size_t t = 0; t < triangles.size(); ++t)
        for (uint32_t v : triangles[t]) emit(v, static_cast<uint32_t>(t));
    }, first, list);
  }

  std::span<const uint32_t> around(uint32_t v) const { return {list.data() + first[v], first[v + 1] - first[v]}; }
};

}  // namespace ooc
