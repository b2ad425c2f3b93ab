#include "renderer/lod.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <string>

#include "ooc/error.h"

namespace ooc::renderer {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr uint64_t kMaxBytes = std::numeric_limits<uint64_t>::max();

// The budget loop adds and subtracts per-tile sizes; a sum of up to 2^32 saturated 64-bit sizes needs
// more than 64 bits to stay exact, and a malformed index may hold absurd triangle counts.
__extension__ typedef unsigned __int128 WideBytes;

uint64_t saturating_add(uint64_t a, uint64_t b) { return a > kMaxBytes - b ? kMaxBytes : a + b; }
uint64_t clamp_to_u64(WideBytes v) { return v > WideBytes(kMaxBytes) ? kMaxBytes : static_cast<uint64_t>(v); }

double distance_to_box(const Vec3d& point, const Box3& box) {
  const Vec3d nearest = max(box.lo, min(point, box.hi));
  return length(point - nearest);
}

// Camera::screen_space_error clamps the distance to dodge a division by zero, which turns "inside the
// box" into a huge but finite number; from inside, any non-zero error may cover the whole screen, so it
// is +infinity there, while an exact level (error 0) stays 0. A NaN or negative error is unusable:
// +infinity, so that it never satisfies a bound and sorts last in the budget queue.
double screen_error_at(const Camera& camera, double error, double distance) {
  if (!(error >= 0)) return kInfinity;
  if (distance > 0) return camera.screen_space_error(error, distance);
  return error > 0 ? kInfinity : 0;
}

// Levels a hand-made or damaged index describes consistently: every per-level array must cover them.
size_t usable_levels(const TileEntry& tile) {
  return std::min({tile.level_end.size(), tile.level_error.size(), tile.level_triangles.size()});
}

// Near and far must enclose everything that could be drawn; index.box should, but tiles are the truth.
// With a loader the tile entries may be loading in other threads, so the node boxes (which hold their
// tiles' boxes in files ooc-build writes) stand in for them.
Box3 drawable_box(const ContainerIndex& index, bool on_demand) {
  Box3 box = index.box;
  if (on_demand && !index.tree.empty()) {
    for (const TreeEntry& node : index.tree) box.add(node.box);
    return box;
  }
  for (const TileEntry& tile : index.tiles) box.add(tile.box);
  return box;
}

// Tiles whose box may intersect the frustum, in the subtrees whose node boxes may too: flags by id.
std::vector<char> visible_tiles(const ContainerIndex& index, const Frustum& frustum, const TileLoader& load) {
  const size_t tile_count = index.tiles.size();
  std::vector<char> visible(tile_count, 0);
  auto tile_is_visible = [&](uint32_t id) {
    const TileEntry& tile = index.tiles[id];
    return usable_levels(tile) > 0 && frustum.intersects(tile.box);
  };
  if (index.tree.empty()) {  // every entry was loaded before (select_lod)
    for (uint32_t id = 0; id < tile_count; ++id) visible[id] = tile_is_visible(id);
    return visible;
  }
  std::vector<char> tile_seen(tile_count, 0), node_seen(index.tree.size(), 0);
  std::vector<uint32_t> pending{0};  // explicit stack: a degenerate tree may be as deep as it is long
  node_seen[0] = 1;
  while (!pending.empty()) {
    const TreeEntry& node = index.tree[pending.back()];
    pending.pop_back();
    // An empty node box says nothing about where its tiles are, so it cannot justify culling them.
    if (!node.box.empty() && !frustum.intersects(node.box)) continue;
    if (load && !node.tiles.empty()) load(node.tiles);
    for (const uint32_t id : node.tiles) {
      if (id >= tile_count || tile_seen[id]) continue;
      tile_seen[id] = 1;
      visible[id] = tile_is_visible(id);
    }
    for (const uint32_t child : node.children) {
      if (child >= index.tree.size() || node_seen[child]) continue;
      node_seen[child] = 1;
      pending.push_back(child);
    }
  }
  return visible;
}

void validate(const Camera& camera, const LodOptions& options) {
  camera.validate();
  if (!std::isfinite(options.pixel_error) || !(options.pixel_error > 0))
    fail(ErrorKind::invalid_argument, "pixel_error: must be finite and > 0 (got " + std::to_string(options.pixel_error) + ")");
}

}  // namespace

uint64_t decoded_bytes_of(uint64_t triangles) {
  // 24 bytes for each of ceil(triangles / 2) vertices plus 12 per triangle = 12 * (2 * triangles + odd).
  const uint64_t odd = triangles & 1;
  if (triangles > (kMaxBytes / 12 - odd) / 2) return kMaxBytes;
  return 12 * (2 * triangles + odd);
}

LodSelection select_lod(const ContainerIndex& index, const Camera& camera, const LodOptions& options, const TileLoader& load) {
  validate(camera, options);

  LodSelection selection;
  selection.tiles_total = index.tiles.size();

  double z_near = 0, z_far = 0;
  if (load && index.tree.empty()) {
    std::vector<uint32_t> all(index.tiles.size());
    for (uint32_t id = 0; id < all.size(); ++id) all[id] = id;
    load(all);  // every tile is tested on its own box
  }
  const Box3 box = drawable_box(index, bool(load));
  std::vector<char> visible;
  if (!box.empty()) {
    camera.clip_range(box, z_near, z_far);
    visible = visible_tiles(index, camera.frustum(z_near, z_far), load);
  }

  // Distances are kept for the budget step, which re-evaluates coarser levels of the same tiles.
  std::vector<double> distances;
  for (uint32_t id = 0; id < visible.size(); ++id) {
    if (!visible[id]) continue;
    const TileEntry& tile = index.tiles[id];
    const int finest = static_cast<int>(usable_levels(tile)) - 1;
    const double distance = distance_to_box(camera.eye, tile.box);
    int level = finest;
    if (distance > 0) {
      for (int k = 0; k < finest; ++k)
        if (screen_error_at(camera, tile.level_error[static_cast<size_t>(k)], distance) <= options.pixel_error) {
          level = k;
          break;
        }
    }
    selection.tiles.push_back({id, level, screen_error_at(camera, tile.level_error[static_cast<size_t>(level)], distance)});
    distances.push_back(distance);
  }

  auto decoded_of = [&](const TileLevel& chosen) {
    return decoded_bytes_of(index.tiles[chosen.tile].level_triangles[static_cast<size_t>(chosen.level)]);
  };
  WideBytes decoded = 0;
  for (const TileLevel& chosen : selection.tiles) decoded += decoded_of(chosen);

  if (options.memory_budget > 0 && decoded > options.memory_budget) {
    // Coarsen where it shows least: the smallest error after coarsening first, ties by tile id (the
    // slot order is the tile order), so that the result does not depend on the queue's internals.
    struct Candidate {
      double screen_error;  // of the next-coarser level
      size_t slot;          // in selection.tiles
      bool operator>(const Candidate& o) const {
        return screen_error != o.screen_error ? screen_error > o.screen_error : slot > o.slot;
      }
    };
    std::priority_queue<Candidate, std::vector<Candidate>, std::greater<Candidate>> queue;
    auto push_next_coarser = [&](size_t slot) {
      const TileLevel& chosen = selection.tiles[slot];
      if (chosen.level == 0) return;
      const float error = index.tiles[chosen.tile].level_error[static_cast<size_t>(chosen.level - 1)];
      queue.push({screen_error_at(camera, error, distances[slot]), slot});
    };
    for (size_t slot = 0; slot < selection.tiles.size(); ++slot) push_next_coarser(slot);
    while (decoded > options.memory_budget && !queue.empty()) {
      const Candidate next = queue.top();
      queue.pop();
      TileLevel& chosen = selection.tiles[next.slot];
      decoded -= decoded_of(chosen);
      chosen.level -= 1;
      chosen.screen_error = next.screen_error;
      decoded += decoded_of(chosen);
      selection.budget_limited = true;
      push_next_coarser(next.slot);
    }
  }

  for (const TileLevel& chosen : selection.tiles) {
    const TileEntry& tile = index.tiles[chosen.tile];
    const size_t level = static_cast<size_t>(chosen.level);
    selection.triangles = saturating_add(selection.triangles, tile.level_triangles[level]);
    selection.stream_bytes = saturating_add(selection.stream_bytes, tile.level_end[level]);
  }
  selection.decoded_bytes = clamp_to_u64(decoded);
  selection.tiles_culled = selection.tiles_total - selection.tiles.size();
  return selection;
}

}  // namespace ooc::renderer
