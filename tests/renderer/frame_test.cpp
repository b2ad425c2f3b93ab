// The paging frame (renderer/frame.h): frames drawn from the geometry cache are the frames decoded
// afresh, pixel for pixel, whatever the cache held before (tiles at other levels, next to neighbours
// at other levels); the cache keeps to its budget; a corrupt page is an error that leaves the model
// usable.
#include <filesystem>
#include <fstream>
#include <set>

#include "ooc/error.h"
#include "ooc/synth.h"
#include "renderer/frame.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

// A 20000-face sphere in tiles of at most `patch_faces` faces; empty when the build failed.
std::string build_sphere(const ScratchDir& dir, int patch_faces = 2500) {
  SynthOptions so;
  so.faces = 20000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const auto build = run_command(tool_path("ooc-build") + " " + dir.file("m.ply") + " -o " + dir.file("m.ooc") + " --patch-faces " +
                                 std::to_string(patch_faces) + " --quiet");
  EXPECT_EQ(build.exit_code, 0) << build.output;
  return build.exit_code == 0 ? dir.file("m.ooc") : std::string();
}

TEST(Frame, CachedTilesDrawTheFrameDecodedAfresh) {
  ScratchDir dir;
  const std::string path = build_sphere(dir);
  auto pages = std::make_shared<PageCache>(64 << 20);
  auto geometry = std::make_shared<renderer::GeometryCache>(64 << 20);
  const renderer::PagedModel cached(path, pages, geometry);
  const renderer::PagedModel fresh(path, std::make_shared<PageCache>(64 << 20));
  renderer::OffscreenRenderer r(240, 180);
  const Box3 box = cached.box();
  const Vec3d c = box.center();
  // Far, near and in between: the levels of the tiles and of their neighbours change from view to view.
  std::vector<renderer::Camera> cameras;
  for (double distance : {8.0, 1.2, 3.0, 8.0, 0.7, 20.0}) {
    renderer::Camera camera;
    camera.eye = c + Vec3d{0.3, 0.2, 1.0} * (distance * box.diagonal());
    camera.target = c;
    camera.width = 240;
    camera.height = 180;
    cameras.push_back(camera);
  }
  renderer::FrameOptions options;
  options.lod.pixel_error = 0.5;
  uint64_t decoded = 0, drawn = 0;
  std::set<uint64_t> triangle_counts;
  for (size_t k = 0; k < cameras.size(); ++k) {
    renderer::FrameStats a, b;
    const renderer::Image from_cache = cached.render_frame(r, nullptr, cameras[k], options, &a);
    const renderer::Image afresh = fresh.render_frame(r, nullptr, cameras[k], options, &b);
    EXPECT_EQ(from_cache.rgba, afresh.rgba) << "view " << k;
    EXPECT_EQ(b.tiles_decoded + b.tiles_occluded, b.tiles_visible);
    EXPECT_EQ(a.tiles_occluded, b.tiles_occluded);
    EXPECT_EQ(a.tiles_drawn, b.tiles_drawn);
    EXPECT_EQ(a.triangles, b.triangles);
    decoded += a.tiles_decoded;
    triangle_counts.insert(a.triangles);
    drawn += a.tiles_drawn;
    if (k == 3) {
      EXPECT_EQ(a.tiles_decoded, 0u) << "the first view again: every tile is cached";
    }
  }
  EXPECT_LT(decoded, drawn);
  EXPECT_GE(triangle_counts.size(), 3u) << "the views show different levels";
  const auto stats = geometry->stats();
  EXPECT_GT(stats.hits, 0u);
  EXPECT_LE(stats.bytes, stats.budget_bytes);
}

// Occlusion culling skips tiles hidden behind nearer ones without changing a pixel: close-ups of a
// closed sphere of 40 tiles, from outside, at its surface and from inside, drawn with and without it.
TEST(Frame, OcclusionCullingSkipsHiddenTilesAndKeepsTheImage) {
  ScratchDir dir;
  ASSERT_FALSE(build_sphere(dir, 500).empty());
  renderer::OffscreenRenderer r(200, 150);
  const Box3 box = renderer::PagedModel(dir.file("m.ooc"), std::make_shared<PageCache>(64 << 20)).box();
  const Vec3d c = box.center();
  const double radius = 0.5 * (box.hi.x - box.lo.x);
  uint64_t occluded = 0;
  for (double distance : {3.0, 1.3, 1.05, 0.5}) {  // in radii from the centre; 0.5: inside
    renderer::Camera camera;
    camera.eye = c + normalized(Vec3d{0.3, 0.2, 1.0}) * (distance * radius);
    camera.target = c;
    camera.width = 200;
    camera.height = 150;
    renderer::FrameOptions with, without;
    without.occlusion = false;
    renderer::FrameStats a, b;
    // Fresh models, so that the bytes each one reads are the frame's.
    const renderer::PagedModel culled(dir.file("m.ooc"), std::make_shared<PageCache>(64 << 20));
    const renderer::PagedModel all(dir.file("m.ooc"), std::make_shared<PageCache>(64 << 20));
    const renderer::Image ia = culled.render_frame(r, nullptr, camera, with, &a);
    const renderer::Image ib = all.render_frame(r, nullptr, camera, without, &b);
    EXPECT_EQ(ia.rgba, ib.rgba) << "distance " << distance;
    EXPECT_EQ(a.tiles_visible, b.tiles_visible);
    EXPECT_EQ(a.tiles_drawn + a.tiles_occluded, a.tiles_visible);
    EXPECT_EQ(b.tiles_occluded, 0u);
    EXPECT_EQ(b.tiles_drawn, b.tiles_visible);
    EXPECT_LE(culled.container().bytes_read(), all.container().bytes_read());
    if (distance == 1.3) {
      EXPECT_GT(a.tiles_occluded, a.tiles_visible / 4) << "the far side of the sphere is hidden";
      EXPECT_LT(culled.container().bytes_read(), all.container().bytes_read());
    }
    if (distance == 0.5) {
      EXPECT_EQ(a.tiles_occluded, 0u) << "from inside, nothing hides anything";
    }
    occluded += a.tiles_occluded;
  }
  EXPECT_GT(occluded, 0u);
}

// A frame reads the tile entries of the subtrees its frustum reaches, not the whole index (container
// 5.0): a narrow view of a 49-tile sphere (4 blocks) leaves some blocks unread, and draws the image of a
// model whose every entry was loaded first.
TEST(Frame, ACloseUpReadsTheTileEntriesInViewOnly) {
  ScratchDir dir;
  ASSERT_FALSE(build_sphere(dir, 500).empty());
  const renderer::PagedModel lazy(dir.file("m.ooc"), std::make_shared<PageCache>(64 << 20));
  const renderer::PagedModel loaded(dir.file("m.ooc"), std::make_shared<PageCache>(64 << 20));
  loaded.container().load_all_tiles();
  const size_t tiles = lazy.index().tiles.size();
  ASSERT_GT(lazy.index().blocks.size(), 2u) << tiles << " tiles";
  for (uint32_t t = 0; t < tiles; ++t) ASSERT_FALSE(lazy.container().tile_loaded(t));
  const Box3 box = lazy.box();
  renderer::Camera camera;
  // From the centre, looking up through a narrow field: the frustum holds the top cap only.
  camera.eye = box.center();
  camera.target = box.center() + Vec3d{0, 0, 1};
  camera.up = {0, 1, 0};
  camera.fov_y_degrees = 20;
  camera.width = 200;
  camera.height = 150;
  renderer::OffscreenRenderer r(200, 150);
  renderer::FrameStats a, b;
  const renderer::Image got = lazy.render_frame(r, nullptr, camera, {}, &a);
  const renderer::Image want = loaded.render_frame(r, nullptr, camera, {}, &b);
  EXPECT_EQ(got.rgba, want.rgba);
  EXPECT_EQ(a.tiles_visible, b.tiles_visible);
  EXPECT_GT(a.tiles_drawn, 0u);
  size_t unread = 0;
  for (uint32_t t = 0; t < tiles; ++t) unread += !lazy.container().tile_loaded(t);
  EXPECT_GT(unread, 0u) << "every block was read for a close-up";
  EXPECT_LT(lazy.container().bytes_read(), loaded.container().bytes_read());
}

TEST(Frame, TheGeometryCacheKeepsToItsBudget) {
  ScratchDir dir;
  const std::string path = build_sphere(dir);
  auto geometry = std::make_shared<renderer::GeometryCache>(200 << 10);  // a few tiles' worth
  const renderer::PagedModel model(path, std::make_shared<PageCache>(64 << 20), geometry);
  renderer::OffscreenRenderer r(160, 120);
  for (int k = 0; k < 6; ++k) {
    const renderer::Camera camera = renderer::Camera::orbit(model.box(), k, 6, {0, 1, 0}, 45, 160, 120);
    model.render_frame(r, nullptr, camera, {});
    const auto stats = geometry->stats();
    EXPECT_LE(stats.bytes, stats.budget_bytes);
  }
  EXPECT_GT(geometry->stats().evictions, 0u);
}

TEST(Frame, ACorruptPageIsAnErrorAndTheModelStaysUsable) {
  ScratchDir dir;
  const std::string good = build_sphere(dir);
  const std::string bad = dir.file("bad.ooc");
  std::filesystem::copy_file(good, bad);
  {
    std::fstream f(bad, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(200);
    f.put('\x7f');
  }
  const renderer::PagedModel model(bad, std::make_shared<PageCache>(64 << 20), std::make_shared<renderer::GeometryCache>(64 << 20));
  renderer::OffscreenRenderer r(64, 48);
  const renderer::Camera camera = renderer::Camera::fit(model.box(), {0, 0, -1}, {0, 1, 0}, 45, 64, 48);
  for (int attempt = 0; attempt < 2; ++attempt) {
    try {
      model.render_frame(r, nullptr, camera, {});
      ADD_FAILURE() << "a corrupt page rendered";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::corrupt) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.ooc"), std::string::npos) << e.what();
    }
  }
  // A camera that needs no page of the damaged range still renders (here: looking away from the model).
  renderer::Camera away = camera;
  away.target = camera.eye + (camera.eye - camera.target);
  EXPECT_NO_THROW(model.render_frame(r, nullptr, away, {}));
}

}  // namespace
}  // namespace ooc::test
