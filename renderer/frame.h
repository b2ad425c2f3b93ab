// One frame of the paging renderer: the tiles of a container that a camera sees, at the level the
// screen needs (renderer/lod.h), read through the container's page cache, decoded as one batch
// (OpenCL or C++, kernels/batch_decoder.h) and drawn offscreen (renderer/render.h). ooc-view and the
// render service (ooc-serve) both render through it.
//
// Contracts: PagedModel opens a container (header and index only) and throws ooc::Error naming the
// file. render_frame() is thread-safe for distinct renderers and decoders (one of each per thread);
// the model and its page cache are shared. Errors of the container (a corrupt page) and of the camera
// or options (invalid_argument) come out as ooc::Error and leave the model usable.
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
};

struct FrameStats {
  uint64_t tiles_total = 0, tiles_visible = 0, tiles_drawn = 0, triangles = 0;
  bool budget_limited = false;
  double select_seconds = 0, read_seconds = 0, decode_seconds = 0, upload_seconds = 0, render_seconds = 0;
};

class PagedModel {
 public:
  PagedModel(const std::string& path, std::shared_ptr<PageCache> cache);
  const std::string& path() const { return path_; }
  const Container& container() const { return *container_; }
  const ContainerIndex& index() const { return container_->index(); }
  const Box3& box() const { return container_->index().box; }

  // Selects, reads, decodes (with `decoder`, or in C++ when it is null) and renders one frame.
  Image render_frame(OffscreenRenderer& renderer, const kernels::OpenClBatchDecoder* decoder, const Camera& camera,
                     const FrameOptions& options, FrameStats* stats = nullptr) const;

 private:
  std::string path_;
  std::unique_ptr<Container> container_;
  codec::CodingParams params_;
};

// Decoded tiles as the renderer draws them (pointers into `geometry`, which must outlive the result).
std::vector<DrawMesh> draw_meshes(const std::vector<kernels::TileGeometry>& geometry);

}  // namespace ooc::renderer
