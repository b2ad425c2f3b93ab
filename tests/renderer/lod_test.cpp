#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <vector>

#include "ooc/error.h"
#include "renderer/lod.h"
#include "tests/test_support.h"

namespace ooc::renderer {
namespace {

constexpr int kGrid = 16;  // tiles per side of the test grid
const std::vector<float> kLevelError{0.1f, 0.05f, 0.025f, 0.0125f, 0.0f};
const std::vector<uint64_t> kLevelTriangles{32, 128, 512, 2048, 8192};
const std::vector<uint32_t> kLevelEnd{200, 800, 3200, 12800, 51200};
constexpr int kFinest = 4;

uint32_t grid_id(int i, int j) { return static_cast<uint32_t>(j * kGrid + i); }

Box3 make_box(const Vec3d& lo, const Vec3d& hi) {
  Box3 b;
  b.add(lo);
  b.add(hi);
  return b;
}

TileEntry make_tile(const Box3& box) {
  TileEntry t;
  t.box = box;
  t.level_error = kLevelError;
  t.level_triangles = kLevelTriangles;
  t.level_end = kLevelEnd;
  return t;
}

// A 16 x 16 grid of unit tiles on z = 0 (tile (i, j) covers [i, i+1] x [j, j+1]), under a root with one
// child per quadrant.
ContainerIndex grid_index() {
  ContainerIndex index;
  for (int j = 0; j < kGrid; ++j)
    for (int i = 0; i < kGrid; ++i)
      index.tiles.push_back(make_tile(make_box({double(i), double(j), -0.01}, {double(i + 1), double(j + 1), 0.01})));
  for (const TileEntry& t : index.tiles) index.box.add(t.box);
  index.tree.resize(5);
  index.tree[0].box = index.box;
  index.tree[0].children = {1, 2, 3, 4};
  for (int q = 0; q < 4; ++q) {
    TreeEntry& node = index.tree[static_cast<size_t>(q + 1)];
    const int i0 = (q % 2) * kGrid / 2, j0 = (q / 2) * kGrid / 2;
    for (int j = j0; j < j0 + kGrid / 2; ++j)
      for (int i = i0; i < i0 + kGrid / 2; ++i) {
        node.tiles.push_back(grid_id(i, j));
        node.box.add(index.tiles[grid_id(i, j)].box);
      }
  }
  return index;
}

Camera make_camera(const Vec3d& eye, const Vec3d& target, const Vec3d& up) {
  Camera c;
  c.eye = eye;
  c.target = target;
  c.up = up;
  c.fov_y_degrees = 45;
  c.width = 800;
  c.height = 600;
  return c;
}

// Straight down on the grid's centre from high above: the whole grid in view, far away.
Camera far_camera() { return make_camera({8, 8, 200}, {8, 8, 0}, {0, 1, 0}); }
// Low over the corner at the origin, looking along row 0 towards the far edge.
Camera close_camera() { return make_camera({-1, 0.5, 1}, {6, 0.5, 0}, {0, 0, 1}); }
// Over the middle of the grid, looking diagonally across it.
Camera oblique_camera() { return make_camera({3, 2, 1.5}, {12, 13, 0}, {0, 0, 1}); }

// Recomputed here rather than shared with the implementation, so that a mistake there shows.
double distance_to(const Vec3d& p, const Box3& b) {
  const double dx = std::max({b.lo.x - p.x, 0.0, p.x - b.hi.x});
  const double dy = std::max({b.lo.y - p.y, 0.0, p.y - b.hi.y});
  const double dz = std::max({b.lo.z - p.z, 0.0, p.z - b.hi.z});
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

// Level per tile id, -1 where the tile is not selected.
std::vector<int> levels_by_tile(const LodSelection& s, size_t tile_count) {
  std::vector<int> levels(tile_count, -1);
  for (const TileLevel& t : s.tiles) levels[t.tile] = t.level;
  return levels;
}

Frustum frustum_for(const ContainerIndex& index, const Camera& camera) {
  double zn = 0, zf = 0;
  camera.clip_range(index.box, zn, zf);
  return camera.frustum(zn, zf);
}

TEST(Lod, DecodedBytesCountVerticesAndTriangles) {
  EXPECT_EQ(decoded_bytes_of(0), 0u);
  // 8192 triangles: 4096 vertices x 24 bytes + 8192 x 12 bytes.
  EXPECT_EQ(decoded_bytes_of(8192), 4096u * 24 + 8192u * 12);
  EXPECT_EQ(decoded_bytes_of(1), 1u * 24 + 12);  // half a vertex rounds up
  EXPECT_LT(decoded_bytes_of(100), decoded_bytes_of(101));
  EXPECT_EQ(decoded_bytes_of(std::numeric_limits<uint64_t>::max()), std::numeric_limits<uint64_t>::max());
}

TEST(Lod, CameraLookingAwaySeesNoTile) {
  const ContainerIndex index = grid_index();
  const LodSelection s = select_lod(index, make_camera({8, 8, 5}, {8, 8, 10}, {0, 1, 0}), {});
  EXPECT_TRUE(s.tiles.empty());
  EXPECT_EQ(s.tiles_total, 256u);
  EXPECT_EQ(s.tiles_culled, 256u);
  EXPECT_EQ(s.triangles, 0u);
  EXPECT_EQ(s.stream_bytes, 0u);
  EXPECT_EQ(s.decoded_bytes, 0u);
}

TEST(Lod, FarCameraSeesEveryTileAtTheCoarsestLevel) {
  const ContainerIndex index = grid_index();
  const LodSelection s = select_lod(index, far_camera(), {});
  ASSERT_EQ(s.tiles.size(), 256u);
  EXPECT_EQ(s.tiles_culled, 0u);
  for (size_t k = 0; k < s.tiles.size(); ++k) {
    EXPECT_EQ(s.tiles[k].tile, k) << "ascending tile ids";
    EXPECT_EQ(s.tiles[k].level, 0);
    EXPECT_GT(s.tiles[k].screen_error, 0);
    EXPECT_LE(s.tiles[k].screen_error, 1);
  }
  EXPECT_FALSE(s.budget_limited);
}

TEST(Lod, CloseCameraRefinesNearTheEyeAndCoarsensFarAway) {
  const ContainerIndex index = grid_index();
  const Camera camera = close_camera();
  LodOptions options;
  options.pixel_error = 3;  // spreads row 0 over four levels, from the finest at the eye to level 1
  const LodSelection s = select_lod(index, camera, options);
  const std::vector<int> levels = levels_by_tile(s, index.tiles.size());
  // Along row 0 the distance to the eye grows with i, so the level may only get coarser.
  std::vector<int> row;
  for (int i = 0; i < kGrid; ++i)
    if (levels[grid_id(i, 0)] >= 0) row.push_back(levels[grid_id(i, 0)]);
  ASSERT_GE(row.size(), 8u) << "row 0 should be mostly in view";
  for (size_t k = 1; k < row.size(); ++k) EXPECT_LE(row[k], row[k - 1]) << "at visible tile " << k << " of row 0";
  EXPECT_EQ(row.front(), kFinest);
  EXPECT_LE(row.back(), 1);
  EXPECT_GE(std::set<int>(row.begin(), row.end()).size(), 4u) << "the level should step down several times";
  // And the levels as a whole are finer than from far away.
  const LodSelection far = select_lod(index, far_camera(), options);
  EXPECT_GT(s.triangles / std::max<size_t>(s.tiles.size(), 1), far.triangles / far.tiles.size());
}

TEST(Lod, EveryLevelIsTheCoarsestWithinThePixelError) {
  const ContainerIndex index = grid_index();
  int checked = 0, refined = 0;
  for (const Camera& camera : {far_camera(), close_camera(), oblique_camera()})
    for (const double pixel_error : {0.25, 1.0, 3.0}) {
      LodOptions options;
      options.pixel_error = pixel_error;
      const LodSelection s = select_lod(index, camera, options);
      for (const TileLevel& t : s.tiles) {
        const double d = distance_to(camera.eye, index.tiles[t.tile].box);
        ASSERT_GT(d, 0);
        const size_t level = static_cast<size_t>(t.level);
        const double here = camera.screen_space_error(kLevelError[level], d);
        EXPECT_NEAR(t.screen_error, here, 1e-9 * std::max(1.0, here));
        if (t.level != kFinest) {
          EXPECT_LE(here, pixel_error) << "tile " << t.tile;
        }
        if (t.level > 0) {
          EXPECT_GT(camera.screen_space_error(kLevelError[level - 1], d), pixel_error) << "tile " << t.tile << " could be coarser";
          ++refined;
        }
        ++checked;
      }
    }
  EXPECT_GT(checked, 1000);
  EXPECT_GT(refined, 100) << "the cameras should exercise more than level 0";
}

TEST(Lod, SelectsExactlyTheTilesInTheFrustum) {
  const ContainerIndex index = grid_index();
  for (const Camera& camera : {close_camera(), oblique_camera()}) {
    const LodSelection s = select_lod(index, camera, {});
    const std::vector<int> levels = levels_by_tile(s, index.tiles.size());
    const Frustum frustum = frustum_for(index, camera);
    size_t in_view = 0;
    for (uint32_t id = 0; id < index.tiles.size(); ++id) {
      const bool expected = frustum.intersects(index.tiles[id].box);
      EXPECT_EQ(levels[id] >= 0, expected) << "tile " << id;
      in_view += expected;
    }
    EXPECT_GT(in_view, 0u);
    EXPECT_LT(in_view, index.tiles.size()) << "the camera should leave some tiles out";
    EXPECT_EQ(s.tiles_culled, index.tiles.size() - in_view);
    const auto target_tile = grid_id(static_cast<int>(camera.target.x), static_cast<int>(camera.target.y));
    EXPECT_GE(levels[target_tile], 0) << "the tile under the look-at point";
  }
  // The oblique camera looks towards +x +y: the tile in the opposite corner is behind it.
  const LodSelection s = select_lod(index, oblique_camera(), {});
  EXPECT_EQ(levels_by_tile(s, index.tiles.size())[grid_id(0, 0)], -1);
}

TEST(Lod, SmallerPixelErrorNeverSelectsACoarserLevel) {
  const ContainerIndex index = grid_index();
  for (const Camera& camera : {far_camera(), close_camera(), oblique_camera()}) {
    std::vector<int> previous;
    bool any_finer = false;
    for (const double pixel_error : {8.0, 2.0, 1.0, 0.5, 0.1}) {
      LodOptions options;
      options.pixel_error = pixel_error;
      const std::vector<int> levels = levels_by_tile(select_lod(index, camera, options), index.tiles.size());
      if (!previous.empty())
        for (size_t id = 0; id < levels.size(); ++id) {
          EXPECT_GE(levels[id], previous[id]) << "tile " << id << " at " << pixel_error << " px";
          any_finer = any_finer || levels[id] > previous[id];
        }
      previous = levels;
    }
    EXPECT_TRUE(any_finer);
  }
}

TEST(Lod, MemoryBudgetCoarsensUntilItFits) {
  const ContainerIndex index = grid_index();
  const Camera camera = oblique_camera();
  LodOptions options;
  options.pixel_error = 0.5;
  const LodSelection unlimited = select_lod(index, camera, options);
  ASSERT_FALSE(unlimited.budget_limited);
  options.memory_budget = unlimited.decoded_bytes / 2;
  const LodSelection limited = select_lod(index, camera, options);
  EXPECT_LE(limited.decoded_bytes, options.memory_budget);
  EXPECT_TRUE(limited.budget_limited);
  ASSERT_EQ(limited.tiles.size(), unlimited.tiles.size()) << "the budget changes levels, not visibility";
  // Coarsening goes where it shows least: every level given up costs no more on screen than the next
  // coarser level of any tile that was left alone would have.
  double worst_given_up = 0, cheapest_left = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < limited.tiles.size(); ++k) {
    const TileLevel& a = limited.tiles[k];
    const TileLevel& b = unlimited.tiles[k];
    ASSERT_EQ(a.tile, b.tile);
    EXPECT_LE(a.level, b.level) << "tile " << a.tile << " is finer under a budget";
    const double d = distance_to(camera.eye, index.tiles[a.tile].box);
    if (a.level < b.level) worst_given_up = std::max(worst_given_up, a.screen_error);
    if (a.level > 0)
      cheapest_left = std::min(cheapest_left, camera.screen_space_error(kLevelError[static_cast<size_t>(a.level - 1)], d));
  }
  EXPECT_GT(worst_given_up, 0);
  EXPECT_LE(worst_given_up, cheapest_left);
  // A budget the selection already meets changes nothing.
  options.memory_budget = unlimited.decoded_bytes;
  const LodSelection roomy = select_lod(index, camera, options);
  EXPECT_FALSE(roomy.budget_limited);
  EXPECT_EQ(roomy.decoded_bytes, unlimited.decoded_bytes);
}

TEST(Lod, TinyBudgetLeavesEveryTileAtLevelZero) {
  const ContainerIndex index = grid_index();
  LodOptions options;
  options.pixel_error = 0.5;
  options.memory_budget = 1;
  const LodSelection s = select_lod(index, close_camera(), options);
  ASSERT_FALSE(s.tiles.empty());
  for (const TileLevel& t : s.tiles) EXPECT_EQ(t.level, 0) << "tile " << t.tile;
  EXPECT_TRUE(s.budget_limited);
  EXPECT_EQ(s.decoded_bytes, s.tiles.size() * decoded_bytes_of(kLevelTriangles[0]));
  EXPECT_GT(s.decoded_bytes, options.memory_budget) << "level 0 is the floor even when over budget";
}

TEST(Lod, BudgetTiesGoToTheLowerTileId) {
  // Two identical tiles: same distance, same errors; the budget allows coarsening only one of them.
  ContainerIndex index;
  const Box3 box = make_box({0, 0, -0.01}, {1, 1, 0.01});
  index.tiles = {make_tile(box), make_tile(box)};
  index.box = box;
  const Camera camera = make_camera({0.5, -1, 1}, {0.5, 0.5, 0}, {0, 0, 1});
  LodOptions options;
  const LodSelection unlimited = select_lod(index, camera, options);
  ASSERT_EQ(unlimited.tiles.size(), 2u);
  const int level = unlimited.tiles[0].level;
  ASSERT_GT(level, 0);
  ASSERT_EQ(unlimited.tiles[1].level, level);
  options.memory_budget = unlimited.decoded_bytes - 1;
  const LodSelection limited = select_lod(index, camera, options);
  EXPECT_EQ(limited.tiles[0].level, level - 1);
  EXPECT_EQ(limited.tiles[1].level, level);
}

TEST(Lod, RejectsABadPixelErrorOrCamera) {
  const ContainerIndex index = grid_index();
  for (const double bad : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    LodOptions options;
    options.pixel_error = bad;
    try {
      select_lod(index, far_camera(), options);
      ADD_FAILURE() << "pixel_error " << bad << " accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::invalid_argument);
      EXPECT_NE(std::string(e.what()).find("pixel_error"), std::string::npos) << e.what();
    }
  }
  Camera bad_camera = far_camera();
  bad_camera.target = bad_camera.eye;
  EXPECT_THROW(select_lod(index, bad_camera, {}), Error);
}

// A quadtree over the grid down to one tile per leaf, with a tile-less pass-through node above every
// inner node: the shape simplified_tree() removes.
ContainerIndex quadtree_index() {
  ContainerIndex index = grid_index();
  index.tree.clear();
  struct Square {
    int i0, j0, size;
    uint32_t node;
  };
  index.tree.push_back({});
  std::vector<Square> pending{{0, 0, kGrid, 0}};
  while (!pending.empty()) {
    const Square q = pending.back();
    pending.pop_back();
    for (int j = q.j0; j < q.j0 + q.size; ++j)
      for (int i = q.i0; i < q.i0 + q.size; ++i) index.tree[q.node].box.add(index.tiles[grid_id(i, j)].box);
    if (q.size == 1) {
      index.tree[q.node].tiles = {grid_id(q.i0, q.j0)};
      continue;
    }
    for (int k = 0; k < 4; ++k) {
      const auto pass = static_cast<uint32_t>(index.tree.size());
      index.tree.push_back({});
      index.tree.push_back({});
      index.tree[q.node].children.push_back(pass);
      index.tree[pass].children = {pass + 1};
      const int h = q.size / 2;
      pending.push_back({q.i0 + (k % 2) * h, q.j0 + (k / 2) * h, h, pass + 1});
    }
  }
  for (uint32_t n = static_cast<uint32_t>(index.tree.size()); n-- > 0;)
    for (uint32_t c : index.tree[n].children) index.tree[n].box.add(index.tree[c].box);
  return index;
}

TEST(Lod, TheSimplifiedTreeSelectsTheSameTiles) {
  const ContainerIndex full = quadtree_index();
  ContainerIndex simple = full;
  simple.tree = simplified_tree(full.tree);
  EXPECT_LT(simple.tree.size(), full.tree.size() / 4);
  for (const Camera& camera : {far_camera(), close_camera(), oblique_camera(), make_camera({4, 4, 3}, {9, 11, 0}, {0, 0, 1})}) {
    const LodSelection a = select_lod(full, camera, {});
    const LodSelection b = select_lod(simple, camera, {});
    ASSERT_EQ(a.tiles.size(), b.tiles.size());
    for (size_t i = 0; i < a.tiles.size(); ++i) {
      EXPECT_EQ(a.tiles[i].tile, b.tiles[i].tile);
      EXPECT_EQ(a.tiles[i].level, b.tiles[i].level);
    }
    EXPECT_GT(a.tiles.size(), 0u);
  }
  // Fewer tiles than the whole grid for the close camera: the culling is not trivially everything.
  EXPECT_LT(select_lod(simple, close_camera(), {}).tiles.size(), full.tiles.size());
}

TEST(Lod, EmptyTreeSelectsByTileBoxes) {
  ContainerIndex index = grid_index();
  const LodSelection with_tree = select_lod(index, oblique_camera(), {});
  index.tree.clear();
  const LodSelection without = select_lod(index, oblique_camera(), {});
  ASSERT_EQ(without.tiles.size(), with_tree.tiles.size());
  for (size_t k = 0; k < without.tiles.size(); ++k) {
    EXPECT_EQ(without.tiles[k].tile, with_tree.tiles[k].tile);
    EXPECT_EQ(without.tiles[k].level, with_tree.tiles[k].level);
  }
  // index.box is optional: the tiles alone bound the view.
  index.box = Box3{};
  EXPECT_EQ(select_lod(index, oblique_camera(), {}).tiles.size(), with_tree.tiles.size());
}

TEST(Lod, TreeNodesCullTheirSubtrees) {
  ContainerIndex index = grid_index();
  // Quadrant 1 (i < 8, j < 8) holds tile (3, 3), in view of the far camera; a node box placed behind
  // the camera must hide its whole subtree, which shows that the walk trusts the tree.
  const LodSelection before = select_lod(index, far_camera(), {});
  ASSERT_EQ(levels_by_tile(before, index.tiles.size())[grid_id(3, 3)], 0);
  index.tree[1].box = make_box({0, 0, 500}, {8, 8, 501});
  const LodSelection after = select_lod(index, far_camera(), {});
  EXPECT_EQ(after.tiles.size(), 256u - 64u);
  EXPECT_EQ(levels_by_tile(after, index.tiles.size())[grid_id(3, 3)], -1);
  // An empty node box is no reason to cull.
  index.tree[1].box = Box3{};
  EXPECT_EQ(select_lod(index, far_camera(), {}).tiles.size(), 256u);
}

// A container opened with its tile entries on demand (container 5.0) loads what the loader is asked
// for: only the tiles of nodes whose boxes meet the frustum, and the selection is the one made with
// every entry present.
TEST(Lod, TheLoaderIsAskedOnlyForTheSubtreesInView) {
  const ContainerIndex full = grid_index();
  for (const Camera& camera : {close_camera(), oblique_camera(), far_camera()}) {
    ContainerIndex lazy = full;
    for (TileEntry& t : lazy.tiles) t = TileEntry{};  // as Container::open(..., on_demand) leaves them
    std::set<uint32_t> asked;
    const LodSelection got = select_lod(lazy, camera, {}, [&](std::span<const uint32_t> ids) {
      for (uint32_t id : ids) {
        asked.insert(id);
        lazy.tiles[id] = full.tiles[id];
      }
    });
    const LodSelection want = select_lod(full, camera, {});
    EXPECT_EQ(levels_by_tile(got, full.tiles.size()), levels_by_tile(want, full.tiles.size()));
    std::set<uint32_t> reached;
    const Frustum frustum = frustum_for(full, camera);
    for (size_t q = 1; q < full.tree.size(); ++q)
      if (frustum.intersects(full.tree[q].box)) reached.insert(full.tree[q].tiles.begin(), full.tree[q].tiles.end());
    EXPECT_EQ(asked, reached);
  }
  // The close camera, low over row 0, reaches three quadrants of four: the fourth's entries are never read.
  ContainerIndex lazy = full;
  size_t asked = 0;
  select_lod(lazy, close_camera(), {}, [&](std::span<const uint32_t> ids) { asked += ids.size(); });
  EXPECT_EQ(asked, 3 * full.tiles.size() / 4);
}

TEST(Lod, DuplicatesAndBadIdsInTheTreeCountOnce) {
  ContainerIndex index = grid_index();
  index.tree[0].children.push_back(1);    // quadrant 1 reachable twice
  index.tree[2].children.push_back(0);    // a cycle back to the root
  index.tree[3].tiles.push_back(grid_id(0, 0));  // a tile listed by two nodes
  index.tree[4].tiles.push_back(9999);     // out of range
  index.tree[4].children.push_back(77);    // out of range
  const LodSelection s = select_lod(index, far_camera(), {});
  ASSERT_EQ(s.tiles.size(), 256u);
  for (size_t k = 0; k < s.tiles.size(); ++k) EXPECT_EQ(s.tiles[k].tile, k);
  EXPECT_EQ(s.tiles_culled, 0u);
  // Tiles no node lists are not drawn: the tree is the index of what exists.
  index.tree[4].tiles.clear();
  EXPECT_EQ(select_lod(index, far_camera(), {}).tiles.size(), 256u - 64u);
}

TEST(Lod, EyeInsideATileShowsItsFinestLevel) {
  ContainerIndex index = grid_index();
  const Camera camera = make_camera({0.5, 0.5, 0.005}, {8, 8, 0}, {0, 0, 1});
  const LodSelection s = select_lod(index, camera, {});
  const auto inside = std::find_if(s.tiles.begin(), s.tiles.end(), [](const TileLevel& t) { return t.tile == 0; });
  ASSERT_NE(inside, s.tiles.end());
  EXPECT_EQ(inside->level, kFinest);
  EXPECT_EQ(inside->screen_error, 0) << "an exact level stays exact even at distance 0";
  // With an inexact finest level the error seen from inside is unbounded, not a huge finite number.
  for (TileEntry& t : index.tiles) t.level_error.back() = 0.001f;
  const LodSelection inexact = select_lod(index, camera, {});
  ASSERT_FALSE(inexact.tiles.empty());
  ASSERT_EQ(inexact.tiles[0].tile, 0u);
  EXPECT_EQ(inexact.tiles[0].level, kFinest);
  EXPECT_TRUE(std::isinf(inexact.tiles[0].screen_error));
}

TEST(Lod, TotalsMatchTheChosenLevels) {
  const ContainerIndex index = grid_index();
  for (const Camera& camera : {far_camera(), close_camera(), oblique_camera()}) {
    LodOptions options;
    options.pixel_error = 0.7;
    const LodSelection s = select_lod(index, camera, options);
    uint64_t triangles = 0, stream = 0, decoded = 0;
    for (const TileLevel& t : s.tiles) {
      const size_t level = static_cast<size_t>(t.level);
      triangles += kLevelTriangles[level];
      stream += kLevelEnd[level];
      decoded += decoded_bytes_of(kLevelTriangles[level]);
    }
    EXPECT_GT(triangles, 0u);
    EXPECT_EQ(s.triangles, triangles);
    EXPECT_EQ(s.stream_bytes, stream);
    EXPECT_EQ(s.decoded_bytes, decoded);
    EXPECT_EQ(s.tiles_total, index.tiles.size());
    EXPECT_EQ(s.tiles.size() + s.tiles_culled, s.tiles_total);
  }
}

TEST(Lod, TilesWithoutLevelsAreNeverSelected) {
  ContainerIndex index = grid_index();
  index.tiles[grid_id(8, 8)].level_end.clear();
  index.tiles[grid_id(9, 9)].level_triangles.resize(2);  // only levels 0..1 described consistently
  const LodSelection s = select_lod(index, make_camera({9, 9, 3}, {9, 9.1, 0}, {0, 1, 0}), {});
  const std::vector<int> levels = levels_by_tile(s, index.tiles.size());
  EXPECT_EQ(levels[grid_id(8, 8)], -1);
  EXPECT_EQ(levels[grid_id(9, 9)], 1) << "the finest level the tile's arrays all describe";
}

}  // namespace
}  // namespace ooc::renderer
