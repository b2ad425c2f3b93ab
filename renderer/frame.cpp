#include "renderer/frame.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <list>
#include <mutex>
#include <unordered_map>

#include "renderer/occlusion.h"

namespace ooc::renderer {

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

uint64_t bytes_of(const kernels::TileGeometry& g) {
  return sizeof g + 4 * (g.positions.size() + g.normals.size() + g.triangles.size());
}

std::atomic<uint64_t> next_model_id{1};

constexpr size_t kOcclusionMinTiles = 16;

}  // namespace

struct GeometryCache::State {
  using Entry = std::pair<std::string, std::shared_ptr<const kernels::TileGeometry>>;
  mutable std::mutex mutex;
  std::list<Entry> lru;  // most recent first
  std::unordered_map<std::string, std::list<Entry>::iterator> where;
  Stats stats;
};

GeometryCache::GeometryCache(uint64_t budget_bytes) : state_(std::make_unique<State>()) { state_->stats.budget_bytes = budget_bytes; }
GeometryCache::~GeometryCache() = default;

std::shared_ptr<const kernels::TileGeometry> GeometryCache::find(const std::string& key) {
  State& s = *state_;
  std::lock_guard lock(s.mutex);
  const auto it = s.where.find(key);
  if (it == s.where.end()) {
    ++s.stats.misses;
    return nullptr;
  }
  ++s.stats.hits;
  s.lru.splice(s.lru.begin(), s.lru, it->second);
  return it->second->second;
}

void GeometryCache::insert(const std::string& key, std::shared_ptr<const kernels::TileGeometry> geometry) {
  State& s = *state_;
  const uint64_t bytes = bytes_of(*geometry);
  std::lock_guard lock(s.mutex);
  if (bytes > s.stats.budget_bytes || s.where.count(key)) return;  // too large to keep, or a racing thread was first
  s.lru.emplace_front(key, std::move(geometry));
  s.where.emplace(key, s.lru.begin());
  s.stats.bytes += bytes;
  while (s.stats.bytes > s.stats.budget_bytes) {
    s.stats.bytes -= bytes_of(*s.lru.back().second);
    s.where.erase(s.lru.back().first);
    s.lru.pop_back();
    ++s.stats.evictions;
  }
}

GeometryCache::Stats GeometryCache::stats() const {
  std::lock_guard lock(state_->mutex);
  Stats out = state_->stats;
  out.entries = state_->lru.size();
  return out;
}

PagedModel::PagedModel(const std::string& path, std::shared_ptr<PageCache> cache, std::shared_ptr<GeometryCache> geometry)
    : path_(path),
      container_(Container::open(path, std::move(cache), TileEntries::on_demand)),
      params_(codec::container_params(*container_)),
      geometry_(std::move(geometry)),
      id_(next_model_id++) {}

Image PagedModel::render_frame(OffscreenRenderer& renderer, const kernels::OpenClBatchDecoder* decoder, const Camera& camera,
                               const FrameOptions& options, FrameStats* stats) const {
  FrameStats local;
  FrameStats& st = stats ? *stats : local;
  st = FrameStats{};

  auto start = std::chrono::steady_clock::now();
  // Only the entries of the subtrees the frustum reaches are read (a close-up of a large model needs
  // a fraction of them).
  const LodSelection chosen = select_lod(index(), camera, options.lod, [this](std::span<const uint32_t> ids) { container_->load_tiles(ids); });
  st.tiles_total = chosen.tiles_total;
  st.tiles_visible = chosen.tiles.size();
  st.budget_limited = chosen.budget_limited;
  std::vector<std::pair<uint32_t, int>> tiles;
  tiles.reserve(chosen.tiles.size());
  for (const auto& t : chosen.tiles) tiles.push_back({t.tile, t.level});
  // Nearest box first (ties by tile id): the waves of the occlusion test, and the drawing order.
  auto box_of = [&](size_t i) { return index().tiles[tiles[i].first].box; };
  std::vector<size_t> order(tiles.size());
  std::vector<double> distance(tiles.size());
  Box3 clip_box;
  for (size_t i = 0; i < tiles.size(); ++i) {
    order[i] = i;
    const Box3 b = box_of(i);
    clip_box.add(b);
    const Vec3d nearest = max(b.lo, min(camera.eye, b.hi));
    distance[i] = length(nearest - camera.eye);
  }
  std::sort(order.begin(), order.end(), [&](size_t x, size_t y) { return distance[x] < distance[y] || (distance[x] == distance[y] && x < y); });
  // The key of a tile: the model, the tile, its level, and its neighbours' levels as read_requests
  // gives them to the decoder (the whole selection, whatever the waves draw).
  const kernels::ShownLevels levels = kernels::shown_levels(index(), tiles);
  st.select_seconds = seconds_since(start);

  if (renderer.width() != camera.width || renderer.height() != camera.height) renderer.resize(camera.width, camera.height);
  renderer.begin(camera, clip_box, options.render);
  RenderStats rs;
  const size_t n = order.size();
  // With few tiles, each is a large share of the frame and the readbacks (tens of ms at 1080p) cost
  // more than the tiles they might save.
  const bool occlusion = options.occlusion && n >= kOcclusionMinTiles;
  size_t done = 0, wave = occlusion ? std::max<size_t>(1, n / 8) : n;
  while (done < n) {
    const size_t end = std::min(n, done + wave);
    std::vector<size_t> batch;
    if (done > 0 && occlusion) {
      start = std::chrono::steady_clock::now();
      const DepthOcclusion depth(renderer.depth(), renderer.view_projection());
      for (size_t k = done; k < end; ++k) {
        if (depth.hidden(box_of(order[k]))) ++st.tiles_occluded;
        else batch.push_back(order[k]);
      }
      st.occlusion_seconds += seconds_since(start);
    } else {
      batch.assign(order.begin() + static_cast<std::ptrdiff_t>(done), order.begin() + static_cast<std::ptrdiff_t>(end));
    }
    done = end;
    wave *= 2;

    start = std::chrono::steady_clock::now();
    std::vector<std::shared_ptr<const kernels::TileGeometry>> shown(batch.size());
    std::vector<std::string> keys(batch.size());
    std::vector<std::pair<uint32_t, int>> missing;
    std::vector<size_t> missing_slot;
    for (size_t j = 0; j < batch.size(); ++j) {
      const uint32_t tile = tiles[batch[j]].first;
      if (geometry_) {
        std::string& key = keys[j];
        auto put = [&key](int64_t v) { key.append(reinterpret_cast<const char*>(&v), sizeof v); };
        put(static_cast<int64_t>(id_));
        put(tile);
        put(levels.at(tile));
        for (int level : kernels::neighbour_levels(index(), tile, levels)) put(level);
        shown[j] = geometry_->find(key);
      }
      if (!shown[j]) {
        missing.push_back(tiles[batch[j]]);
        missing_slot.push_back(j);
      }
    }
    const std::vector<kernels::TileRequest> requests = kernels::read_requests(*container_, missing, tiles);
    st.read_seconds += seconds_since(start);

    start = std::chrono::steady_clock::now();
    if (!requests.empty()) {
      std::vector<kernels::TileGeometry> decoded;
      {
        const kernels::BatchPlan plan = kernels::BatchPlan::build(requests, params_, path_);
        decoded = decoder ? decoder->decode(plan) : kernels::decode_batch_cpu(plan);
      }
      for (size_t j = 0; j < decoded.size(); ++j) {
        auto g = std::make_shared<const kernels::TileGeometry>(std::move(decoded[j]));
        if (geometry_) geometry_->insert(keys[missing_slot[j]], g);
        shown[missing_slot[j]] = std::move(g);
      }
    }
    st.tiles_decoded += requests.size();
    st.decode_seconds += seconds_since(start);

    std::vector<DrawMesh> draw;
    draw.reserve(shown.size());
    for (const auto& g : shown) draw.push_back(draw_mesh(*g));
    for (size_t j : batch) st.drawn.push_back(tiles[j]);
    renderer.draw(draw, &rs);
    st.tiles_drawn += draw.size();
  }
  Image image = renderer.finish(&rs);
  st.triangles = rs.triangles;
  st.upload_seconds = rs.upload_seconds;
  st.render_seconds = rs.draw_seconds + rs.readback_seconds;
  return image;
}

DrawMesh draw_mesh(const kernels::TileGeometry& g) {
  return {g.positions.data(), g.normals.data(), static_cast<uint32_t>(g.positions.size() / 3), g.triangles.data(),
          static_cast<uint32_t>(g.triangles.size() / 3), g.tile, g.shown_level};
}

std::vector<DrawMesh> draw_meshes(const std::vector<kernels::TileGeometry>& geometry) {
  std::vector<DrawMesh> draw;
  draw.reserve(geometry.size());
  for (const auto& g : geometry) draw.push_back(draw_mesh(g));
  return draw;
}

}  // namespace ooc::renderer
