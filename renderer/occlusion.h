// Occlusion culling between the passes of a frame: after the nearest tiles are drawn, a tile whose
// box lies behind the depth buffer everywhere the box may appear cannot show a single pixel, so it is
// neither read nor decoded.
//
// Contracts: built from a depth buffer and the transform it was drawn with (OffscreenRenderer::depth()
// and view_projection()); hidden() is conservative: it says true only when every pixel of the box's
// screen rectangle, grown by one pixel, holds a depth nearer than the box's nearest corner (by a small
// margin), and false whenever a corner lies behind the eye or before the near plane. A box entirely
// outside the viewport is hidden. Pure and thread-compatible.
#pragma once

#include <cstdint>
#include <vector>

#include "renderer/camera.h"
#include "renderer/render.h"

namespace ooc::renderer {

class DepthOcclusion {
 public:
  DepthOcclusion(const OffscreenRenderer::DepthImage& depth, const Mat4& view_projection);
  bool hidden(const Box3& box) const;

 private:
  static constexpr int kBlock = 8;  // pixels per side of a block of the coarse (farthest) depth
  int width_ = 0, height_ = 0, blocks_x_ = 0, blocks_y_ = 0;
  std::vector<float> farthest_;  // per block: the farthest depth of its pixels
  Mat4 view_projection_;
};

}  // namespace ooc::renderer
