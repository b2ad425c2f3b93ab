// The selection step of the ROI/LOD loader: which tiles of a container a camera sees, and at which
// level of its progressive stream each is shown, so that the screen-space error stays under a pixel
// bound and, optionally, the decoded geometry under a memory budget.
//
// Contracts: select_lod() refuses an invalid camera (Camera::validate()) and a pixel error that is not
// finite and > 0 with an invalid_argument ooc::Error naming the parameter; it reads only the index
// (tree boxes, children, tiles; per tile its box and level_error/level_end/level_triangles) and never
// throws on a malformed one: child and tile ids out of range are ignored, a node or tile reachable
// twice counts once, a node with an empty box is descended into rather than culled, a tile with an
// empty box or no levels is never visible. With an empty tree every tile is tested on its own box.
// A tile is visible when its box may intersect the view frustum (near and far enclose every box of the
// index) and it lies in subtrees whose node boxes do too. Each visible tile gets the coarsest level
// whose screen-space error at the distance from the eye to its box is <= pixel_error; the finest level
// when none is, or when the eye is inside the box. Under a memory budget, tiles are then coarsened one
// level at a time, the one whose next-coarser level has the smallest screen-space error first (ties
// by tile id), until the decoded estimate fits or every tile is at level 0. Deterministic; time
// O(tree nodes + tiles x levels x log tiles), that is O(tiles log tiles) for a bounded level count.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "ooc/container.h"
#include "renderer/camera.h"

namespace ooc::renderer {

struct LodOptions {
  double pixel_error = 1;       // largest screen-space error allowed, pixels (> 0, finite)
  uint64_t memory_budget = 0;   // bytes of decoded geometry the selection may need; 0 = no limit
};

struct TileLevel {
  uint32_t tile = 0;
  int level = 0;
  double screen_error = 0;  // of the chosen level, pixels (+infinity: a non-zero error seen from inside the box)
};

struct LodSelection {
  std::vector<TileLevel> tiles;  // visible tiles, ascending tile id
  uint64_t tiles_total = 0;      // index.tiles.size()
  uint64_t tiles_culled = 0;     // tiles_total - tiles.size(): outside the frustum, unreachable, empty
  uint64_t triangles = 0;        // sum of level_triangles at the chosen levels
  uint64_t stream_bytes = 0;     // sum of level_end at the chosen levels (bytes to read)
  uint64_t decoded_bytes = 0;    // sum of decoded_bytes_of(level_triangles) at the chosen levels
  bool budget_limited = false;   // some tile is coarser than the pixel error asked because of the budget
};

// Bytes a tile shown with `triangles` triangles needs decoded: positions and normals as float
// (24 bytes per vertex, about triangles / 2 vertices on a closed-ish surface) and 3 x uint32 per
// triangle. Saturates at UINT64_MAX instead of wrapping.
uint64_t decoded_bytes_of(uint64_t triangles);

// Called with the tiles a tree node lists (with every tile when the tree is empty) before select_lod
// reads their entries, so that a container opened with TileEntries::on_demand reads only the entries
// of the subtrees the frustum reaches (Container::load_tiles); entries are read only after the loader
// returned for them, so other threads may load other blocks meanwhile. With a loader, near and far
// come from index.box and the node boxes (which hold their tiles' boxes in files ooc-build writes, so
// the selection is the one made with every entry).
using TileLoader = std::function<void(std::span<const uint32_t> tiles)>;

LodSelection select_lod(const ContainerIndex& index, const Camera& camera, const LodOptions& options, const TileLoader& load = {});

}  // namespace ooc::renderer
