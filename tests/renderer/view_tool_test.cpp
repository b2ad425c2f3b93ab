// ooc-view as a program: a container renders like the PLY it came from (image PSNR), an orbit reuses
// the page cache, statistics are written, and bad usage is a clear error that leaves no image.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>

#include "ooc/mesh_io.h"

#include "ooc/synth.h"
#include "renderer/render.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

double background_share(const renderer::Image& image) {
  size_t other = 0;
  for (size_t i = 0; i < image.rgba.size(); i += 4) other += !(image.rgba[i] == 255 && image.rgba[i + 1] == 255 && image.rgba[i + 2] == 255);
  return 1.0 - double(other) / double(image.rgba.size() / 4);
}

double image_psnr(const renderer::Image& a, const renderer::Image& b) {
  double sum = 0;
  size_t n = 0;
  for (size_t i = 0; i < a.rgba.size(); ++i) {
    if (i % 4 == 3) continue;
    const double d = double(a.rgba[i]) - double(b.rgba[i]);
    sum += d * d;
    ++n;
  }
  return 10 * std::log10(255.0 * 255.0 / std::max(sum / double(n), 1e-12));
}

TEST(ViewTool, AContainerRendersLikeItsMeshAndAnOrbitReusesTheCache) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 20000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const auto build = run_command(tool_path("ooc-build") + " " + dir.file("m.ply") + " -o " + dir.file("m.ooc") + " --patch-faces 3000 --quiet");
  ASSERT_EQ(build.exit_code, 0) << build.output;
  // One camera for both (fitting would frame the container's box, which the level errors grow).
  const TriangleMesh mesh = load_mesh(dir.file("m.ply"));
  Box3 box;
  for (const Vec3f& p : mesh.positions) box.add(p);
  const Vec3d c = box.center();
  const double d = 1.5 * box.diagonal();
  char camera[256];
  std::snprintf(camera, sizeof camera, " --eye %.9g,%.9g,%.9g --target %.9g,%.9g,%.9g ", c.x, c.y, c.z + d, c.x, c.y, c.z);
  const std::string view = opencl_env() + tool_path("ooc-view") + " --width 320 --height 240 ";
  const auto a = run_command(view + camera + dir.file("m.ooc") + " -o " + dir.file("a.png") + " --stats " + dir.file("a.json"));
  ASSERT_EQ(a.exit_code, 0) << a.output;
  const auto b = run_command(view + camera + dir.file("m.ply") + " -o " + dir.file("b.png") + " -q");
  ASSERT_EQ(b.exit_code, 0) << b.output;
  const renderer::Image ia = renderer::read_png(dir.file("a.png")), ib = renderer::read_png(dir.file("b.png"));
  ASSERT_EQ(ia.width, 320);
  ASSERT_EQ(ia.height, 240);
  const double share = 1 - background_share(ia);
  EXPECT_GT(share, 0.08);  // a sphere seen from 1.5 diagonals: about 12% of the image
  EXPECT_LT(share, 0.85);
  EXPECT_NEAR(share, 1 - background_share(ib), 0.02) << "the silhouettes agree";
  EXPECT_GE(image_psnr(ia, ib), 30.0);
  const auto stats = nlohmann::json::parse(read_text(dir.file("a.json")));
  ASSERT_EQ(stats.size(), 1u);
  EXPECT_GT(stats[0]["triangles_drawn"].get<uint64_t>(), 10000u);
  EXPECT_GT(stats[0]["bytes_read"].get<uint64_t>(), 1000u);
  EXPECT_EQ(stats[0]["tiles_visible"], stats[0]["tiles_total"]);  // the whole model is in view
  // An orbit at the fit distance: every tile stays at its level, so after the first frame nothing is
  // read or decoded (the tiles come from the geometry cache): an orbit draws without occlusion culling
  // by default, which would read the tiles each new side shows.
  const auto orbit = run_command(view + dir.file("m.ooc") + " --orbit 3 --out-dir " + dir.file("orbit") + " --stats " + dir.file("o.json") + " -q");
  ASSERT_EQ(orbit.exit_code, 0) << orbit.output;
  const auto frames = nlohmann::json::parse(read_text(dir.file("o.json")));
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_GT(frames[0]["bytes_read"].get<uint64_t>(), 0u);
  EXPECT_EQ(frames[0]["tiles_occluded"].get<uint64_t>(), 0u);
  for (int f = 1; f < 3; ++f) {
    EXPECT_EQ(frames[f]["bytes_read"].get<uint64_t>(), 0u) << "frame " << f;
    EXPECT_EQ(frames[f]["tiles_decoded"].get<uint64_t>(), 0u) << "frame " << f;
    EXPECT_EQ(frames[f]["tiles_drawn"], frames[0]["tiles_drawn"]);
  }
  EXPECT_EQ(list_dir(dir.file("orbit")), (std::vector<std::string>{"frame-0000.png", "frame-0001.png", "frame-0002.png"}));
}

TEST(ViewTool, BadUsageIsAClearErrorAndLeavesNoImage) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 2000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const std::string view = opencl_env() + tool_path("ooc-view") + " --width 64 --height 48 ";
  struct Case {
    std::string args, expect;
    int code;
  };
  const std::vector<Case> cases = {
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --orbit 2", "--orbit needs --out-dir", 2},
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --eye 1,2,3", "--eye and --target go together", 2},
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --eye 1,2 --target 0,0,0", "--eye: expected three finite numbers", 2},
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --eye 0,0,1 --target 0,0,0 --up 0,0,1", "up", 2},
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --width 0", "--width", 2},
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --fov 180", "--fov", 2},
      {dir.file("missing.ooc") + " -o " + dir.file("x.png"), "missing.ooc", 1},
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --color-by rainbow", "--color-by", 2},
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --occlusion maybe", "--occlusion", 2},
      // (CLI11's own check printed the largest double, 309 digits, as the upper bound.)
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --pixel-error 0", "--pixel-error: '0' is not a positive finite number", 2},
      {dir.file("m.ply") + " -o " + dir.file("x.png") + " --pixel-error nan", "--pixel-error: 'nan' is not a positive finite number", 2},
  };
  for (const Case& c : cases) {
    const auto r = run_command(view + c.args);
    EXPECT_EQ(r.exit_code, c.code) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.expect), std::string::npos) << c.args << "\n" << r.output;
  }
  EXPECT_EQ(list_dir(dir.path()), (std::vector<std::string>{"m.ply"}));
}

}  // namespace
}  // namespace ooc::test
