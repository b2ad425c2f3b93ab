#include "renderer/occlusion.h"

#include <algorithm>
#include <cmath>

namespace ooc::renderer {

namespace {
// Window depths of the box and of the buffer come through different float roundings (the shader's
// transform, the 24-bit buffer): a box is hidden only when it is clearly behind.
constexpr double kDepthMargin = 1e-5;
}  // namespace

DepthOcclusion::DepthOcclusion(const OffscreenRenderer::DepthImage& depth, const Mat4& view_projection)
    : width_(depth.width), height_(depth.height), view_projection_(view_projection) {
  if (width_ <= 0 || height_ <= 0 || depth.depth.size() != size_t(width_) * size_t(height_)) {
    width_ = height_ = 0;
    return;
  }
  blocks_x_ = (width_ + kBlock - 1) / kBlock;
  blocks_y_ = (height_ + kBlock - 1) / kBlock;
  farthest_.assign(size_t(blocks_x_) * size_t(blocks_y_), 0.0f);
  for (int y = 0; y < height_; ++y) {
    const float* row = &depth.depth[size_t(y) * size_t(width_)];
    float* blocks = &farthest_[size_t(y / kBlock) * size_t(blocks_x_)];
    for (int x = 0; x < width_; ++x) blocks[x / kBlock] = std::max(blocks[x / kBlock], row[x]);
  }
}

bool DepthOcclusion::hidden(const Box3& box) const {
  if (width_ == 0 || box.empty()) return false;
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY, nearest = INFINITY;
  for (int c = 0; c < 8; ++c) {
    const Vec3d p{(c & 1) ? box.hi.x : box.lo.x, (c & 2) ? box.hi.y : box.lo.y, (c & 4) ? box.hi.z : box.lo.z};
    double w = 0;
    const Vec3d ndc = view_projection_.transform_point(p, &w);
    // Behind the eye or before the near plane: the rectangle below would not bound the box.
    if (!(w > 0) || !(ndc.z >= -1) || !std::isfinite(ndc.x) || !std::isfinite(ndc.y)) return false;
    x0 = std::min(x0, ndc.x);
    x1 = std::max(x1, ndc.x);
    y0 = std::min(y0, ndc.y);
    y1 = std::max(y1, ndc.y);
    nearest = std::min(nearest, 0.5 * ndc.z + 0.5);
  }
  if (x1 < -1 || x0 > 1 || y1 < -1 || y0 > 1) return true;  // outside the viewport
  // Pixels (x, y) whose centres the rectangle may reach, grown by one; rows bottom-up as GL's.
  auto pixel = [](double ndc, int size) { return (ndc * 0.5 + 0.5) * size; };
  const int px0 = std::max(0, static_cast<int>(std::floor(pixel(x0, width_))) - 1);
  const int px1 = std::min(width_ - 1, static_cast<int>(std::ceil(pixel(x1, width_))) + 1);
  const int py0 = std::max(0, static_cast<int>(std::floor(pixel(y0, height_))) - 1);
  const int py1 = std::min(height_ - 1, static_cast<int>(std::ceil(pixel(y1, height_))) + 1);
  const double limit = nearest - kDepthMargin;
  for (int by = py0 / kBlock; by <= py1 / kBlock; ++by)
    for (int bx = px0 / kBlock; bx <= px1 / kBlock; ++bx)
      if (!(farthest_[size_t(by) * size_t(blocks_x_) + size_t(bx)] < limit)) return false;
  return true;
}

}  // namespace ooc::renderer
