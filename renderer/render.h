// Offscreen rendering of tile meshes with OSMesa (llvmpipe) for ooc-view, the render service and the
// tests, and PNG files of the result.
//
// Contracts: an OffscreenRenderer owns one OSMesa context (OpenGL 4.5 core, else 3.3 core) and is used
// from one thread at a time; render() makes the context current, so several renderers may live in one
// process. Sizes outside 1..4096, a camera whose viewport differs from the renderer's, a supersample
// other than 1 or 2 and meshes with missing arrays or out-of-range indices are invalid_argument errors;
// a missing OpenGL feature, a shader that does not compile or an OpenGL error is an unsupported error
// carrying what failed. Images are RGBA8 with the top row first. write_png leaves either the complete
// file or nothing under its path.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "renderer/camera.h"

namespace ooc::renderer {

enum class ColorBy { none, tile, level };
// "none" | "tile" | "level"; anything else is an invalid_argument error naming the value.
ColorBy parse_color_by(const std::string& name);

// One tile's geometry, owned by the caller and read only during render().
struct DrawMesh {
  const float* positions = nullptr;     // xyz per vertex
  const float* normals = nullptr;       // xyz per vertex (unit)
  uint32_t vertices = 0;
  const uint32_t* triangles = nullptr;  // 3 vertex indices per triangle
  uint32_t triangle_count = 0;
  uint32_t tile = 0;  // for ColorBy::tile
  int level = 0;      // for ColorBy::level
};

struct RenderOptions {
  std::array<float, 3> background{1.0f, 1.0f, 1.0f};  // linear 0..1, clamped
  ColorBy color_by = ColorBy::none;
  int supersample = 1;  // 1, or 2: render at twice the size and average 2 x 2 blocks
};

// RGBA8, top row first (upright).
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgba;
};

struct RenderStats {
  double upload_seconds = 0;    // buffer creation and copies
  double draw_seconds = 0;      // clear, draw calls and glFinish
  double readback_seconds = 0;  // glReadPixels, row flip and the supersample average
  uint64_t triangles = 0;
};

class OffscreenRenderer {
 public:
  OffscreenRenderer(int width, int height);
  ~OffscreenRenderer();
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  int width() const;
  int height() const;
  // Changes the output size (1..4096 each; invalid_argument otherwise); the framebuffer is remade on
  // the next render(). Cheap when the size is unchanged.
  void resize(int width, int height);
  // GL_VERSION of the context, e.g. "4.5 (Core Profile) Mesa 22.3.6".
  std::string gl_version() const;

  // Draws the meshes with depth testing and two-sided lighting (Lambert + ambient + a little Blinn-Phong
  // specular from a headlight), near/far from camera.clip_range over the meshes' bounding box. The base
  // colour is light grey, or per tile / per level from a fixed palette with ColorBy.
  Image render(const Camera& camera, const std::vector<DrawMesh>& meshes, const RenderOptions& options,
               RenderStats* stats = nullptr);

  // The same frame in passes, for occlusion culling between them: begin() validates the camera and
  // the options, clears, and fixes the near and far planes over `clip_box` (which should hold every
  // mesh the frame will draw); draw() adds meshes, depth-tested against all drawn before; depth()
  // reads the depth buffer as it stands; finish() reads the image back and ends the frame. render() is
  // begin() over the meshes' box, one draw() and finish(). draw(), depth() and finish() outside a
  // begun frame are invalid_argument errors. Stats are added to, not reset.
  void begin(const Camera& camera, const Box3& clip_box, const RenderOptions& options);
  void draw(const std::vector<DrawMesh>& meshes, RenderStats* stats = nullptr);
  struct DepthImage {
    int width = 0, height = 0;  // the framebuffer's (the output size times the supersample)
    std::vector<float> depth;   // window depth 0 (near) .. 1 (far, and where nothing is drawn), bottom row first
  };
  DepthImage depth();
  Image finish(RenderStats* stats = nullptr);
  // The frame's world -> clip transform (projection x view), as the depth buffer was drawn with.
  Mat4 view_projection() const;

 private:
  void draw_valid(const std::vector<DrawMesh>& meshes, RenderStats& stats);  // meshes validated
  struct State;
  std::unique_ptr<State> state_;
};

// Writes RGBA8 as an 8-bit RGB PNG (alpha dropped) at zlib level `compression` (0..9; 1 is fast for
// services), atomically. Throws ooc::Error naming the path on failure.
void write_png(const std::string& path, const Image& image, int compression = 6);
// The same PNG in memory (for the render service). Throws ooc::Error on a malformed image or level.
std::vector<uint8_t> encode_png(const Image& image, int compression = 6);
// Reads a PNG (any kind libpng decodes) as RGBA8, top row first. Throws ooc::Error naming the path.
Image read_png(const std::string& path);
// Decodes PNG bytes held in memory; `where` names them in errors.
Image decode_png(const uint8_t* data, size_t size, const std::string& where);

}  // namespace ooc::renderer
