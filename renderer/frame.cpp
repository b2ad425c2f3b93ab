#include "renderer/frame.h"

#include <chrono>

namespace ooc::renderer {

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

PagedModel::PagedModel(const std::string& path, std::shared_ptr<PageCache> cache)
    : path_(path), container_(Container::open(path, std::move(cache))), params_(codec::container_params(*container_)) {}

Image PagedModel::render_frame(OffscreenRenderer& renderer, const kernels::OpenClBatchDecoder* decoder, const Camera& camera,
                               const FrameOptions& options, FrameStats* stats) const {
  FrameStats local;
  FrameStats& st = stats ? *stats : local;
  st = FrameStats{};

  auto start = std::chrono::steady_clock::now();
  const LodSelection chosen = select_lod(index(), camera, options.lod);
  st.tiles_total = chosen.tiles_total;
  st.tiles_visible = chosen.tiles.size();
  st.budget_limited = chosen.budget_limited;
  st.select_seconds = seconds_since(start);

  start = std::chrono::steady_clock::now();
  std::vector<std::pair<uint32_t, int>> tiles;
  tiles.reserve(chosen.tiles.size());
  for (const auto& t : chosen.tiles) tiles.push_back({t.tile, t.level});
  const std::vector<kernels::TileRequest> requests = kernels::read_requests(*container_, tiles);
  st.read_seconds = seconds_since(start);

  start = std::chrono::steady_clock::now();
  std::vector<kernels::TileGeometry> geometry;
  {
    const kernels::BatchPlan plan = kernels::BatchPlan::build(requests, params_, path_);
    geometry = decoder ? decoder->decode(plan) : kernels::decode_batch_cpu(plan);
  }
  st.decode_seconds = seconds_since(start);

  if (renderer.width() != camera.width || renderer.height() != camera.height) renderer.resize(camera.width, camera.height);
  const std::vector<DrawMesh> draw = draw_meshes(geometry);
  RenderStats rs;
  Image image = renderer.render(camera, draw, options.render, &rs);
  st.tiles_drawn = draw.size();
  st.triangles = rs.triangles;
  st.upload_seconds = rs.upload_seconds;
  st.render_seconds = rs.draw_seconds + rs.readback_seconds;
  return image;
}

std::vector<DrawMesh> draw_meshes(const std::vector<kernels::TileGeometry>& geometry) {
  std::vector<DrawMesh> draw;
  draw.reserve(geometry.size());
  for (const auto& g : geometry)
    draw.push_back({g.positions.data(), g.normals.data(), static_cast<uint32_t>(g.positions.size() / 3), g.triangles.data(),
                    static_cast<uint32_t>(g.triangles.size() / 3), g.tile, g.shown_level});
  return draw;
}

}  // namespace ooc::renderer
