// ooc-view: render a container (or a plain PLY, for comparison) offscreen to PNG. For a container it
// selects the tiles in view at the level the screen needs (renderer/lod.h), reads just those pages
// through the page cache, decodes them as one batch (OpenCL or C++), and renders with OSMesa. An orbit
// reuses the cache: only pages not read before are read. Stats per frame go to stdout and, with
// --stats, to a JSON file.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "kernels/batch_decoder.h"
#include "ooc/error.h"
#include "ooc/io.h"
#include "ooc/memory.h"
#include "ooc/mesh_io.h"
#include "ooc/page_cache.h"
#include "renderer/camera.h"
#include "renderer/frame.h"
#include "renderer/render.h"
#include "tools/tool_support.h"

namespace {

using ooc::Vec3d;
using ooc::renderer::Camera;

// Per-vertex normals of a plain mesh (area-weighted), for the PLY path.
std::vector<float> vertex_normals(const ooc::TriangleMesh& m) {
  std::vector<float> n(3 * m.positions.size(), 0.0f);
  for (const auto& t : m.triangles) {
    const ooc::Vec3f a = m.positions[t[0]], b = m.positions[t[1]], c = m.positions[t[2]];
    const ooc::Vec3f f = cross(b - a, c - a);
    for (uint32_t v : t)
      for (int k = 0; k < 3; ++k) n[3 * v + static_cast<uint32_t>(k)] += f[k];
  }
  for (size_t v = 0; v < m.positions.size(); ++v) {
    const float len = std::sqrt(n[3 * v] * n[3 * v] + n[3 * v + 1] * n[3 * v + 1] + n[3 * v + 2] * n[3 * v + 2]);
    if (len > 0)
      for (int k = 0; k < 3; ++k) n[3 * v + static_cast<size_t>(k)] /= len;
  }
  return n;
}

}  // namespace

int main(int argc, char** argv) {
  ooc::tools::prefer_huge_pages(argv);
  CLI::App app("Render an ooc container (only the tiles and levels the view needs) or a PLY mesh offscreen to PNG.", "ooc-view");
  std::string input, output = "frame.png", eye_text, target_text, up_text = "0,1,0", fit_text = "0,0,-1", device = "auto", color_by = "none",
                     stats_path, out_dir, memory_text = "1G";
  double fov = 45, pixel_error = 1;
  int width = 1920, height = 1080, orbit = 0, supersample = 1, compression = 1;
  bool quiet = false;
  app.add_option("input", input, "Container (.ooc) or mesh (.ply)")->required();
  app.add_option("-o,--output", output, "PNG to write (one frame)");
  app.add_option("--eye", eye_text, "Camera position x,y,z (with --target)");
  app.add_option("--target", target_text, "Point looked at x,y,z (with --eye)");
  app.add_option("--up", up_text, "Up direction x,y,z");
  app.add_option("--fit", fit_text, "Frame the whole model looking along this direction x,y,z (default when no --eye)");
  app.add_option("--fov", fov, "Vertical field of view, degrees")->check(ooc::tools::finite_range(1.0, 179.0));
  app.add_option("--width", width, "Image width")->check(CLI::Range(1, 4096));
  app.add_option("--height", height, "Image height")->check(CLI::Range(1, 4096));
  app.add_option("--pixel-error", pixel_error, "Largest screen-space error of the levels shown, pixels")->check(ooc::tools::positive_finite());
  app.add_option("--memory", memory_text, "Page cache and decoded geometry budget (e.g. 1G)")->check(ooc::tools::byte_size_validator());
  app.add_option("--device", device, "Decode with OpenCL (opencl), in C++ (cpu), or OpenCL when a device works (auto)")
      ->check(CLI::IsMember({"auto", "opencl", "cpu"}));
  app.add_option("--color-by", color_by, "Colour by none, tile or level")->check(CLI::IsMember({"none", "tile", "level"}));
  app.add_option("--supersample", supersample, "Render at 2x and average (1 or 2)")->check(CLI::IsMember({1, 2}));
  app.add_option("--png-compression", compression, "zlib level of the PNG (0-9; 1, the default, is the fastest and on renders about as small as 6)")->check(CLI::Range(0, 9));
  app.add_option("--orbit", orbit, "Render N frames around the model into --out-dir")->check(CLI::Range(1, 3600));
  app.add_option("--out-dir", out_dir, "Folder for the --orbit frames (frame-0000.png, ...)");
  app.add_option("--stats", stats_path, "Write per-frame statistics as JSON");
  std::string occlusion_mode = "auto";
  app.add_option("--occlusion", occlusion_mode,
                 "Skip tiles hidden behind nearer ones (on), or read and draw every tile in view (off: the same image, more bytes); "
                 "auto: on for one frame, off for --orbit, which shows every side and so decodes each tile once")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  app.add_flag("-q,--quiet", quiet, "Print nothing on success");
  return ooc::tools::run(app, argc, argv, [&] {
    const double t_start = ooc::tools::now_seconds();
    if (orbit > 0 && out_dir.empty()) ooc::fail(ooc::ErrorKind::invalid_argument, "--orbit needs --out-dir");
    if (eye_text.empty() != target_text.empty()) ooc::fail(ooc::ErrorKind::invalid_argument, "--eye and --target go together");
    const uint64_t memory = ooc::parse_byte_size(memory_text, "--memory");
    const Vec3d up = ooc::tools::parse_vec3(up_text, "--up");
    ooc::renderer::RenderOptions render_options;
    render_options.color_by = ooc::renderer::parse_color_by(color_by);
    render_options.supersample = supersample;

    // The model: a container (decoded per frame from what the view needs) or a plain mesh.
    const bool is_container = std::filesystem::path(input).extension() == ".ooc";
    std::shared_ptr<ooc::PageCache> cache;
    std::unique_ptr<ooc::renderer::PagedModel> model;
    ooc::TriangleMesh plain;
    std::vector<float> plain_normals;
    ooc::Box3 box;
    ooc::kernels::Selection selection;
    std::unique_ptr<ooc::kernels::OpenClBatchDecoder> opencl;
    if (is_container) {
      // Half the budget for pages, a quarter for decoded tiles kept between frames, a quarter for a frame's.
      cache = std::make_shared<ooc::PageCache>(memory / 2);
      model = std::make_unique<ooc::renderer::PagedModel>(input, cache, std::make_shared<ooc::renderer::GeometryCache>(memory / 4));
      box = model->box();
      selection = ooc::kernels::select_device(ooc::kernels::parse_device_choice(device));
      if (selection.context) opencl = std::make_unique<ooc::kernels::OpenClBatchDecoder>(*selection.context);
      if (!quiet) std::printf("device: %s\n", selection.note.c_str());
    } else {
      plain = ooc::load_mesh(input);
      plain_normals = vertex_normals(plain);
      for (const auto& p : plain.positions) box.add(p);
    }
    ooc::renderer::OffscreenRenderer renderer(width, height);

    const int frames = orbit > 0 ? orbit : 1;
    if (orbit > 0) std::filesystem::create_directories(out_dir);
    nlohmann::json all = nlohmann::json::array();
    for (int frame = 0; frame < frames; ++frame) {
      Camera camera;
      if (orbit > 0) {
        camera = Camera::orbit(box, frame, frames, up, fov, width, height);
      } else if (!eye_text.empty()) {
        camera.eye = ooc::tools::parse_vec3(eye_text, "--eye");
        camera.target = ooc::tools::parse_vec3(target_text, "--target");
        camera.up = up;
        camera.fov_y_degrees = fov;
        camera.width = width;
        camera.height = height;
      } else {
        camera = Camera::fit(box, ooc::tools::parse_vec3(fit_text, "--fit"), up, fov, width, height);
      }
      camera.validate();
      nlohmann::json stats;
      const double t0 = ooc::tools::now_seconds();
      ooc::renderer::Image image;
      if (model) {
        ooc::renderer::FrameOptions options;
        options.lod.pixel_error = pixel_error;
        options.lod.memory_budget = memory / 4;
        options.render = render_options;
        options.occlusion = occlusion_mode == "on" || (occlusion_mode == "auto" && orbit == 0);
        const uint64_t read_before = model->container().bytes_read();
        const auto cache_before = cache->stats();
        ooc::renderer::FrameStats fs;
        image = model->render_frame(renderer, opencl.get(), camera, options, &fs);
        const auto cache_after = cache->stats();
        stats["tiles_total"] = fs.tiles_total;
        stats["tiles_visible"] = fs.tiles_visible;
        stats["bytes_read"] = model->container().bytes_read() - read_before;
        stats["cache_hits"] = cache_after.hits - cache_before.hits;
        stats["cache_misses"] = cache_after.misses - cache_before.misses;
        stats["budget_limited"] = fs.budget_limited;
        stats["select_s"] = fs.select_seconds;
        stats["read_s"] = fs.read_seconds;
        stats["decode_s"] = fs.decode_seconds;
        stats["tiles_drawn"] = fs.tiles_drawn;
        stats["tiles_decoded"] = fs.tiles_decoded;
        stats["tiles_occluded"] = fs.tiles_occluded;
        stats["occlusion_s"] = fs.occlusion_seconds;
        stats["triangles_drawn"] = fs.triangles;
        stats["upload_s"] = fs.upload_seconds;
        stats["render_s"] = fs.render_seconds;
      } else {
        const std::vector<ooc::renderer::DrawMesh> draw{
            {reinterpret_cast<const float*>(plain.positions.data()), plain_normals.data(), static_cast<uint32_t>(plain.positions.size()),
             reinterpret_cast<const uint32_t*>(plain.triangles.data()), static_cast<uint32_t>(plain.triangles.size()), 0, 0}};
        ooc::renderer::RenderStats rs;
        image = renderer.render(camera, draw, render_options, &rs);
        stats["tiles_drawn"] = 1;
        stats["triangles_drawn"] = rs.triangles;
        stats["upload_s"] = rs.upload_seconds;
        stats["render_s"] = rs.draw_seconds + rs.readback_seconds;
      }
      const double t4 = ooc::tools::now_seconds();
      char name[64];
      std::snprintf(name, sizeof name, "frame-%04d.png", frame);
      const std::string path = orbit > 0 ? (std::filesystem::path(out_dir) / name).string() : output;
      ooc::renderer::write_png(path, image, compression);
      const double t5 = ooc::tools::now_seconds();
      stats["frame"] = frame;
      stats["png"] = path;
      stats["png_s"] = t5 - t4;
      stats["frame_s"] = t5 - t0;
      stats["resident_bytes"] = ooc::current_rss_bytes();
      if (frame == 0) stats["first_frame_since_start_s"] = t5 - t_start;
      if (!quiet) std::printf("%s\n", stats.dump().c_str());
      all.push_back(stats);
    }
    if (!stats_path.empty()) {
      const std::string text = all.dump(2) + "\n";
      ooc::write_file_atomically(stats_path, text.data(), text.size());
    }
    return 0;
  });
}
