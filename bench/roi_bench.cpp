// How much of a container a close-up view reads: for several views that show about `--share` of the
// model's surface, the LOD/ROI selection at a pixel error, the bytes read from the file through the
// page cache (header, index and pages), and the decode of what was selected.
//
// The shown share of a view is measured on the finest decoded model: the area of the triangles that
// face the camera, whose centroid projects inside the viewport and is the nearest (within 1%) in its
// cell of a coarse depth buffer, over the whole area. Each view looks
// at a surface point along its normal; its distance is bisected until the share is within 20% of the
// target. Views are deterministic (points spread over the tiles). Each view is then drawn as ooc-view
// draws it (renderer::PagedModel::render_frame, C++ decoder, occlusion culling unless --no-occlusion).
#include <array>
#include <map>
#include <set>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "codec/model_coder.h"
#include "kernels/batch_decoder.h"
#include "ooc/container.h"
#include "ooc/page_cache.h"
#include "renderer/camera.h"
#include "renderer/frame.h"
#include "renderer/lod.h"
#include "tools/tool_support.h"

namespace {

struct SurfaceSample {
  ooc::Vec3d centroid, normal;  // normal: not normalized, oriented by the triangle
  double area;
  uint32_t tile;
};

double shown_share(const std::vector<SurfaceSample>& samples, double total, const ooc::renderer::Camera& camera,
                   std::map<uint32_t, double>* per_tile = nullptr) {
  const ooc::renderer::Mat4 m = camera.projection(1e-9, 1e9) * camera.view();
  constexpr int kCellsX = 384, kCellsY = 216;
  std::vector<double> nearest(kCellsX * kCellsY, INFINITY);
  std::vector<int> cell(samples.size(), -1);
  std::vector<double> depth(samples.size(), 0);
  for (size_t i = 0; i < samples.size(); ++i) {
    const SurfaceSample& s = samples[i];
    if (!(dot(s.normal, camera.eye - s.centroid) > 0)) continue;  // facing away
    double w = 0;
    const ooc::Vec3d ndc = m.transform_point(s.centroid, &w);
    if (!(w > 0 && std::fabs(ndc.x) <= 1 && std::fabs(ndc.y) <= 1)) continue;
    const int cx = std::min(kCellsX - 1, static_cast<int>((ndc.x + 1) * 0.5 * kCellsX));
    const int cy = std::min(kCellsY - 1, static_cast<int>((ndc.y + 1) * 0.5 * kCellsY));
    cell[i] = cy * kCellsX + cx;
    depth[i] = w;
    nearest[static_cast<size_t>(cell[i])] = std::min(nearest[static_cast<size_t>(cell[i])], w);
  }
  double shown = 0;
  for (size_t i = 0; i < samples.size(); ++i)
    if (cell[i] >= 0 && depth[i] <= nearest[static_cast<size_t>(cell[i])] * 1.01) {
      shown += samples[i].area;
      if (per_tile) (*per_tile)[samples[i].tile] += samples[i].area;
    }
  return shown / total;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Bytes a close-up view reads from a container (LOD/ROI selection through the page cache).", "ooc-bench-roi");
  std::string input;
  double share = 0.05, pixel_error = 1;
  int width = 1920, height = 1080, views = 5;
  app.add_option("input", input, "Container (.ooc)")->required();
  app.add_option("--share", share, "Share of the surface each view shows")->check(CLI::Range(1e-4, 1.0));
  app.add_option("--pixel-error", pixel_error, "Screen-space error bound, pixels")->check(CLI::PositiveNumber);
  app.add_option("--width", width)->check(CLI::Range(1, 4096));
  app.add_option("--height", height)->check(CLI::Range(1, 4096));
  app.add_option("--views", views, "Number of views")->check(CLI::Range(1, 100));
  bool occlusion = true, detail = false;
  int share_level = ooc::codec::kMaxLevels;
  app.add_option("--share-level", share_level, "Measure the shown shares on this level of every tile (default: the finest; coarser for models too large to decode whole)")
      ->check(CLI::Range(0, ooc::codec::kMaxLevels));
  app.add_flag("--detail", detail, "Also print the drawn tiles by level");
  app.add_flag("!--no-occlusion", occlusion, "Read every tile the selection keeps (no occlusion culling)");
  return ooc::tools::run(app, argc, argv, [&] {
    // The finest model (or --share-level), once, for the shares.
    const auto whole = ooc::Container::open(input);
    const auto& index = whole->index();
    const auto params = ooc::codec::container_params(*whole);
    std::vector<std::pair<uint32_t, int>> all;
    for (uint32_t t = 0; t < index.tiles.size(); ++t) all.push_back({t, share_level});
    const auto plan = ooc::kernels::BatchPlan::build(ooc::kernels::read_requests(*whole, all), params, input);
    const auto finest = ooc::kernels::decode_batch_cpu(plan);
    std::vector<SurfaceSample> samples;
    double total = 0;
    for (const auto& g : finest)
      for (size_t i = 0; i < g.triangles.size(); i += 3) {
        ooc::Vec3d p[3];
        for (int c = 0; c < 3; ++c) {
          const uint32_t v = g.triangles[i + static_cast<size_t>(c)];
          p[c] = {g.positions[3 * v], g.positions[3 * v + 1], g.positions[3 * v + 2]};
        }
        const ooc::Vec3d n = cross(p[1] - p[0], p[2] - p[0]);
        const double area = 0.5 * length(n);
        samples.push_back({(p[0] + p[1] + p[2]) / 3.0, n, area, g.tile});
        total += area;
      }
    const double diagonal = index.box.diagonal();
    // The header and the index, which every view reads; the tile blocks, of which a view reads those the
    // frustum reaches.
    const uint64_t at_open = ooc::Container::open(input, nullptr, ooc::TileEntries::on_demand)->bytes_read();
    const uint64_t blocks = index.blocks.empty() ? 0 : whole->file_bytes() - index.blocks.front().offset;
    std::printf("container: %s, %zu tiles, %llu bytes (header and index %llu, %.1f%%, read by every view; tile blocks %llu, %.1f%%); %zu "
                "triangles for the shares\n",
                input.c_str(), index.tiles.size(), static_cast<unsigned long long>(whole->file_bytes()),
                static_cast<unsigned long long>(at_open), 100.0 * double(at_open) / double(whole->file_bytes()),
                static_cast<unsigned long long>(blocks), 100.0 * double(blocks) / double(whole->file_bytes()), samples.size());
    std::printf("view | shown share | tiles drawn / selected / total | triangles | bytes read | of the file | select ms | occlusion ms | read ms | decode ms\n");
    ooc::renderer::OffscreenRenderer renderer(width, height);
    double worst_fraction = 0;
    for (int view = 0; view < views; ++view) {
      // A surface point (a vertex of a tile spread over the model) and its normal.
      const auto& g = finest[static_cast<size_t>(view) * finest.size() / static_cast<size_t>(views)];
      const size_t v = g.positions.size() / 3 / 2;
      const ooc::Vec3d point{g.positions[3 * v], g.positions[3 * v + 1], g.positions[3 * v + 2]};
      ooc::Vec3d normal{g.normals[3 * v], g.normals[3 * v + 1], g.normals[3 * v + 2]};
      if (!(length(normal) > 0)) normal = {0, 0, 1};
      const ooc::Vec3d up = std::fabs(normal.y) < 0.9 ? ooc::Vec3d{0, 1, 0} : ooc::Vec3d{1, 0, 0};
      auto camera_at = [&](double distance) {
        ooc::renderer::Camera c;
        c.eye = point + normal * distance;
        c.target = point;
        c.up = up;
        c.fov_y_degrees = 45;
        c.width = width;
        c.height = height;
        return c;
      };
      double lo = 1e-4 * diagonal, hi = 2 * diagonal, got = 0;
      ooc::renderer::Camera camera = camera_at(hi);
      for (int i = 0; i < 40; ++i) {
        const double mid = std::sqrt(lo * hi);
        camera = camera_at(mid);
        got = shown_share(samples, total, camera);
        if (std::fabs(got / share - 1) < 0.2) break;
        (got < share ? lo : hi) = mid;
      }
      // A cold start: a fresh container and cache, so every byte the view needs is read; the frame as
      // ooc-view draws it (with occlusion culling unless --no-occlusion).
      auto cache = std::make_shared<ooc::PageCache>(uint64_t{1} << 30);
      const ooc::renderer::PagedModel model(input, cache);
      ooc::renderer::FrameOptions options;
      options.lod.pixel_error = pixel_error;
      options.occlusion = occlusion;
      ooc::renderer::FrameStats fs;
      model.render_frame(renderer, nullptr, camera, options, &fs);
      const uint64_t read = model.container().bytes_read();
      uint64_t entries_read = 0;  // the tile blocks this view read
      for (size_t b = 0; b < index.blocks.size(); ++b)
        if (model.container().tile_loaded(static_cast<uint32_t>(b * index.block_tiles))) entries_read += index.blocks[b].bytes;
      const double fraction = double(read) / double(model.container().file_bytes());
      worst_fraction = std::max(worst_fraction, fraction);
      if (detail) {
        std::map<uint32_t, double> per_tile;
        shown_share(samples, total, camera, &per_tile);
        std::map<uint32_t, int> drawn_level;
        for (const auto& d : fs.drawn) drawn_level[d.first] = d.second;
        std::set<uint32_t> drawn;
        for (const auto& d : fs.drawn) drawn.insert(d.first);
        size_t shown_tiles = 0, shown_drawn = 0, big = 0;
        uint64_t shown_bytes = 0;  // the streams of the tiles that show triangles, at the levels drawn
        for (const auto& [tile, area] : per_tile) {
          ++shown_tiles;
          shown_drawn += drawn.count(tile);
          big += area > 0.01 * total / double(index.tiles.size());
          const auto it = drawn_level.find(tile);
          if (it != drawn_level.end()) {
            const auto& e = index.tiles[tile];
            shown_bytes += e.level_end[static_cast<size_t>(std::min(it->second, e.levels()))];
          }
        }
        std::printf("  tile blocks read: %llu bytes, %.1f%% of the file\n", static_cast<unsigned long long>(entries_read),
                    100.0 * double(entries_read) / double(whole->file_bytes()));
        std::printf("  tiles with shown triangles: %zu (%zu drawn; %zu with more than 1%% of a mean tile's area); their streams at the "
                    "levels drawn: %llu bytes, %.1f%% of the file (what a perfect culling would read, besides the index)\n",
                    shown_tiles, shown_drawn, big, static_cast<unsigned long long>(shown_bytes), 100.0 * double(shown_bytes) / double(whole->file_bytes()));
        // The drawn tiles that show nothing: is any of their surface inside the viewport at all?
        const ooc::renderer::Mat4 m = camera.projection(1e-9, 1e9) * camera.view();
        std::set<uint32_t> in_viewport, facing_in_viewport;
        for (const SurfaceSample& x : samples) {
          if (!drawn.count(x.tile) || per_tile.count(x.tile)) continue;
          double w = 0;
          const ooc::Vec3d ndc = m.transform_point(x.centroid, &w);
          if (w > 0 && std::fabs(ndc.x) <= 1 && std::fabs(ndc.y) <= 1) {
            in_viewport.insert(x.tile);
            if (dot(x.normal, camera.eye - x.centroid) > 0) facing_in_viewport.insert(x.tile);
          }
        }
        std::vector<double> nearest_facing(index.tiles.size(), INFINITY);
        for (const SurfaceSample& x : samples)
          if (facing_in_viewport.count(x.tile) && dot(x.normal, camera.eye - x.centroid) > 0)
            nearest_facing[x.tile] = std::min(nearest_facing[x.tile], length(x.centroid - camera.eye));
        for (uint32_t tile : facing_in_viewport)
          std::printf("    tile %u: nearest facing sample at %.4g (eye to target %.4g)\n", tile, nearest_facing[tile], length(camera.target - camera.eye));
        std::printf("  drawn, nothing shown: %zu (%zu with surface in the viewport, %zu of them facing the eye)\n",
                    drawn.size() - shown_drawn, in_viewport.size(), facing_in_viewport.size());
        // Drawn tiles by level: how many, the bytes of their streams up to that level, and of level 0 alone.
        std::map<int, std::array<uint64_t, 3>> by_level;
        for (const auto& [tile, level] : fs.drawn) {
          const auto& e = index.tiles[tile];
          const int k = std::min(level, e.levels());
          auto& row = by_level[k];
          ++row[0];
          row[1] += e.level_end[static_cast<size_t>(k)];
          row[2] += e.level_end[0];
        }
        for (const auto& [k, row] : by_level)
          std::printf("  level %d: %llu tiles, %llu stream bytes (%llu in level 0)\n", k, static_cast<unsigned long long>(row[0]),
                      static_cast<unsigned long long>(row[1]), static_cast<unsigned long long>(row[2]));
      }
      std::printf("%d | %.3f | %llu / %llu / %zu | %llu | %llu | %.1f%% | %.1f | %.1f | %.1f | %.1f\n", view, got,
                  static_cast<unsigned long long>(fs.tiles_drawn), static_cast<unsigned long long>(fs.tiles_visible), index.tiles.size(),
                  static_cast<unsigned long long>(fs.triangles), static_cast<unsigned long long>(read), 100 * fraction, 1e3 * fs.select_seconds,
                  1e3 * fs.occlusion_seconds, 1e3 * fs.read_seconds, 1e3 * fs.decode_seconds);
    }
    std::printf("largest share of the file read: %.1f%%\n", 100 * worst_fraction);
    return 0;
  });
}
