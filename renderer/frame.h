// One frame of the paging renderer: the tiles of a container that a camera sees, at the level the
// screen needs (renderer/lod.h), read through the container's page cache, decoded as one batch
// (OpenCL or C++, kernels/batch_decoder.h) and drawn offscreen (renderer/render.h). ooc-view and the
// render service (ooc-serve) both render through it.
//
// Contracts: PagedModel opens a container (header and index only) and throws ooc::Error naming the
// file. render_frame() is thread-safe for distinct renderers and decoders (one of each per thread);
// the model, its page cache and its geometry cache are shared. Errors of the container (a corrupt
// page) and of the camera or options (invalid_argument) come out as ooc::Error and leave the model
// usable. A frame drawn from cached tiles is pixel for pixel the frame decoded afresh, and a frame with
// occlusion culling the frame without it. The near and far planes enclose the selected tiles' boxes.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "codec/model_coder.h"
#include "kernels/batch_decoder.h"
#include "ooc/container.h"
#include "ooc/page_cache.h"
#include "renderer/camera.h"
#include "renderer/lod.h"
#include "renderer/render.h"

namespace ooc::renderer {

struct FrameOptions {
  LodOptions lod;
  RenderOptions render;
  // Draw the visible tiles nearest first, in waves (an eighth of them, then twice as many each time),
  // and skip the tiles of a wave that the depth buffer of the waves before hides (renderer/occlusion.h):
  // they are neither read nor decoded. The image is the one drawn without it. Selections of fewer
  // than 16 tiles are drawn in one wave.
  bool occlusion = true;
};

struct FrameStats {
  uint64_t tiles_total = 0, tiles_visible = 0, tiles_drawn = 0, triangles = 0;
  uint64_t tiles_decoded = 0;   // not found in the geometry cache
  uint64_t tiles_occluded = 0;  // visible to the selection, hidden behind nearer tiles: not drawn
  std::vector<std::pair<uint32_t, int>> drawn;  // (tile, level) of every tile drawn, in drawing order
  double occlusion_seconds = 0;  // depth readbacks and box tests

  bool budget_limited = false;
  double select_seconds = 0, read_seconds = 0, decode_seconds = 0, upload_seconds = 0, render_seconds = 0;
};

// Decoded tiles kept between frames under a byte budget (least recently used first out), shared by
// threads and models. A tile's decoded positions depend on its level and on the levels its
// neighbours are shown at (the seam rule), so those make the key. Entries in use by a frame stay
// alive after eviction until that frame is done.
class GeometryCache {
 public:
  explicit GeometryCache(uint64_t budget_bytes);
  ~GeometryCache();
  std::shared_ptr<const kernels::TileGeometry> find(const std::string& key);
  void insert(const std::string& key, std::shared_ptr<const kernels::TileGeometry> geometry);
  struct Stats {
    uint64_t hits = 0, misses = 0, evictions = 0, entries = 0, bytes = 0, budget_bytes = 0;
  };
  Stats stats() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

class PagedModel {
 public:
  // `geometry` may be null: every frame then decodes all it shows. The container is opened with its
  // tile entries on demand: a frame reads those of the subtrees its frustum reaches.
  PagedModel(const std::string& path, std::shared_ptr<PageCache> cache, std::shared_ptr<GeometryCache> geometry = nullptr);
  const std::string& path() const { return path_; }
  const Container& container() const { return *container_; }
  // Tile entries may not be loaded yet: read them through container().tile() or after load_tiles().
  const ContainerIndex& index() const { return container_->index(); }
  const Box3& box() const { return container_->index().box; }

  // Selects, reads, decodes (with `decoder`, or in C++ when it is null) and renders one frame.
  Image render_frame(OffscreenRenderer& renderer, const kernels::OpenClBatchDecoder* decoder, const Camera& camera,
                     const FrameOptions& options, FrameStats* stats = nullptr) const;

 private:
  std::string path_;
  std::unique_ptr<Container> container_;
  codec::CodingParams params_;
  std::shared_ptr<GeometryCache> geometry_;
  uint64_t id_ = 0;  // distinguishes models in a shared geometry cache
};

// Decoded tiles as the renderer draws them (pointers into `geometry`, which must outlive the result).
DrawMesh draw_mesh(const kernels::TileGeometry& geometry);
std::vector<DrawMesh> draw_meshes(const std::vector<kernels::TileGeometry>& geometry);

}  // namespace ooc::renderer
