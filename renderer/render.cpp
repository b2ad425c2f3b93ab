#include "renderer/render.h"

// libOSMesa exports the core entry points itself, so no loader is needed (shared/docs/toolchain.md).
#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>
#include <png.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdio>
#include <cstring>
#include <new>

#include "ooc/error.h"
#include "ooc/io.h"

namespace ooc::renderer {

namespace {

constexpr int kMaxSize = 4096;
constexpr float kAmbient = 0.25f;
constexpr std::array<float, 3> kLightGrey{0.8f, 0.8f, 0.8f};

// Distinct, mid-brightness colours, so that the lighting stays readable on every one of them.
constexpr std::array<std::array<float, 3>, 12> kPalette{{
    {0.90f, 0.35f, 0.30f}, {0.30f, 0.60f, 0.90f}, {0.40f, 0.80f, 0.40f}, {0.95f, 0.70f, 0.25f},
    {0.65f, 0.45f, 0.85f}, {0.30f, 0.80f, 0.80f}, {0.90f, 0.50f, 0.70f}, {0.60f, 0.60f, 0.30f},
    {0.55f, 0.35f, 0.25f}, {0.35f, 0.45f, 0.65f}, {0.75f, 0.85f, 0.35f}, {0.85f, 0.60f, 0.50f},
}};

// Neighbouring tile ids are spatial neighbours too: mixing the bits keeps them from getting
// neighbouring palette entries in a regular pattern.
uint32_t mix_bits(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352du;
  x ^= x >> 15;
  x *= 0x846ca68bu;
  x ^= x >> 16;
  return x;
}

std::array<float, 3> base_color(const DrawMesh& mesh, ColorBy color_by) {
  switch (color_by) {
    case ColorBy::tile:
      return kPalette[mix_bits(mesh.tile) % kPalette.size()];
    case ColorBy::level: {
      // Levels are few and ordered: consecutive levels always get different entries.
      const int n = static_cast<int>(kPalette.size());
      return kPalette[static_cast<size_t>(((mesh.level % n) + n) % n)];
    }
    case ColorBy::none:
      break;
  }
  return kLightGrey;
}

const char* const kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
uniform mat4 mvp;
uniform mat4 view;
out vec3 view_position;
out vec3 view_normal;
void main() {
  view_position = (view * vec4(position, 1.0)).xyz;
  // The view matrix is rigid, so its rotation is its own normal matrix.
  view_normal = mat3(view) * normal;
  gl_Position = mvp * vec4(position, 1.0);
}
)";

const char* const kFragmentShader = R"(#version 330 core
in vec3 view_position;
in vec3 view_normal;
uniform vec3 base_color;
uniform float ambient;
out vec4 color;
void main() {
  vec3 to_eye = normalize(-view_position);
  vec3 n = dot(view_normal, view_normal) > 1e-20 ? normalize(view_normal) : to_eye;
  // Two-sided: the inside of an open surface is lit like its outside.
  if (!gl_FrontFacing) n = -n;
  // A headlight: the light sits at the eye, so the Blinn-Phong half vector is the view direction.
  float lambert = max(dot(n, to_eye), 0.0);
  float specular = 0.15 * pow(lambert, 48.0);
  color = vec4(base_color * (ambient + (1.0 - ambient) * lambert) + vec3(specular), 1.0);
}
)";

std::string hex(unsigned value) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%04x", value);
  return text;
}

void check_gl(const char* during) {
  const GLenum error = glGetError();
  if (error != GL_NO_ERROR) fail(ErrorKind::unsupported, std::string("OpenGL error ") + hex(error) + " " + during);
}

GLuint compile_shader(GLenum kind, const char* source, const char* name) {
  const GLuint shader = glCreateShader(kind);
  if (shader == 0) fail(ErrorKind::unsupported, std::string("glCreateShader failed for the ") + name + " shader");
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (ok != GL_TRUE) {
    GLint length = 0;
    glGetShaderiv(shader, GL_INFO_LOG_LENGTH, &length);
    std::string log(static_cast<size_t>(std::max(length, 1)), '\0');
    glGetShaderInfoLog(shader, length, nullptr, log.data());
    glDeleteShader(shader);
    fail(ErrorKind::unsupported, std::string("the ") + name + " shader does not compile: " + log.c_str());
  }
  return shader;
}

GLuint link_program(GLuint vertex, GLuint fragment) {
  const GLuint program = glCreateProgram();
  glAttachShader(program, vertex);
  glAttachShader(program, fragment);
  glLinkProgram(program);
  // The program keeps what it needs; flagged shaders go when the program does.
  glDeleteShader(vertex);
  glDeleteShader(fragment);
  GLint ok = GL_FALSE;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (ok != GL_TRUE) {
    GLint length = 0;
    glGetProgramiv(program, GL_INFO_LOG_LENGTH, &length);
    std::string log(static_cast<size_t>(std::max(length, 1)), '\0');
    glGetProgramInfoLog(program, length, nullptr, log.data());
    glDeleteProgram(program);
    fail(ErrorKind::unsupported, std::string("the shader program does not link: ") + log.c_str());
  }
  return program;
}

OSMesaContext create_core_context(int major, int minor) {
  // No depth buffer here: drawing goes to a framebuffer object sized for the supersampling.
  const int attributes[] = {OSMESA_FORMAT,
                            OSMESA_RGBA,
                            OSMESA_DEPTH_BITS,
                            0,
                            OSMESA_STENCIL_BITS,
                            0,
                            OSMESA_ACCUM_BITS,
                            0,
                            OSMESA_PROFILE,
                            OSMESA_CORE_PROFILE,
                            OSMESA_CONTEXT_MAJOR_VERSION,
                            major,
                            OSMESA_CONTEXT_MINOR_VERSION,
                            minor,
                            0};
  return OSMesaCreateContextAttribs(attributes, nullptr);
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void validate_mesh(const DrawMesh& mesh, size_t index) {
  auto bad = [&](const std::string& what) {
    fail(ErrorKind::invalid_argument, "render: mesh " + std::to_string(index) + " (tile " + std::to_string(mesh.tile) +
                                          "): " + what);
  };
  if (mesh.triangle_count == 0) return;
  if (!mesh.positions || !mesh.normals) bad("positions or normals missing");
  if (!mesh.triangles) bad("triangles missing");
  // glDrawElements counts indices in a GLsizei.
  if (mesh.triangle_count > static_cast<uint32_t>(INT_MAX / 3)) bad("more than INT_MAX / 3 triangles");
  // An index past the vertex arrays would make the rasterizer read outside the buffers.
  const uint32_t* end = mesh.triangles + size_t{mesh.triangle_count} * 3;
  const uint32_t largest = *std::max_element(mesh.triangles, end);
  if (largest >= mesh.vertices)
    bad("vertex index " + std::to_string(largest) + " out of range (" + std::to_string(mesh.vertices) + " vertices)");
}

// The buffers of one frame, released however the frame ends.
struct FrameBuffers {
  std::vector<GLuint> names;
  ~FrameBuffers() {
    if (!names.empty()) glDeleteBuffers(static_cast<GLsizei>(names.size()), names.data());
  }
};

}  // namespace

ColorBy parse_color_by(const std::string& name) {
  if (name == "none") return ColorBy::none;
  if (name == "tile") return ColorBy::tile;
  if (name == "level") return ColorBy::level;
  fail(ErrorKind::invalid_argument, "color-by: unknown value \"" + name + "\" (expected none, tile or level)");
}

struct OffscreenRenderer::State {
  int width = 0, height = 0;
  OSMesaContext context = nullptr;
  // The context's own framebuffer is never drawn to, but OSMesa needs one to make the context current.
  std::array<uint8_t, 4> unused_pixel{};
  std::string version;
  GLuint program = 0, vertex_array = 0;
  GLint mvp_location = -1, view_location = -1, color_location = -1, ambient_location = -1;
  GLuint framebuffer = 0, color_buffer = 0, depth_buffer = 0;
  int framebuffer_scale = 0;
  std::vector<uint8_t> pixels;  // readback scratch, kept between frames
  // The frame begun: its options and transforms (has_range: the clip box was not empty).
  bool in_frame = false, has_range = false;
  RenderOptions options;
  Mat4 view, view_projection;

  ~State() {
    if (!context) return;
    if (make_current_noexcept()) {
      if (framebuffer) glDeleteFramebuffers(1, &framebuffer);
      if (color_buffer) glDeleteRenderbuffers(1, &color_buffer);
      if (depth_buffer) glDeleteRenderbuffers(1, &depth_buffer);
      if (vertex_array) glDeleteVertexArrays(1, &vertex_array);
      if (program) glDeleteProgram(program);
    }
    OSMesaDestroyContext(context);
  }

  bool make_current_noexcept() { return OSMesaMakeCurrent(context, unused_pixel.data(), GL_UNSIGNED_BYTE, 1, 1) == GL_TRUE; }
  void make_current() {
    if (!make_current_noexcept()) fail(ErrorKind::unsupported, "OSMesaMakeCurrent failed");
  }

  // A colour + depth framebuffer object of scale times the output size, made on first use of a scale.
  void use_framebuffer(int scale) {
    const int w = width * scale, h = height * scale;
    if (framebuffer_scale != scale) {
      GLint largest = 0;
      glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &largest);
      if (w > largest || h > largest)
        fail(ErrorKind::unsupported, "render: " + std::to_string(w) + " x " + std::to_string(h) +
                                         " exceeds GL_MAX_RENDERBUFFER_SIZE " + std::to_string(largest));
      if (!framebuffer) glGenFramebuffers(1, &framebuffer);
      if (!color_buffer) glGenRenderbuffers(1, &color_buffer);
      if (!depth_buffer) glGenRenderbuffers(1, &depth_buffer);
      glBindRenderbuffer(GL_RENDERBUFFER, color_buffer);
      glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, w, h);
      glBindRenderbuffer(GL_RENDERBUFFER, depth_buffer);
      glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, w, h);
      glBindFramebuffer(GL_FRAMEBUFFER, framebuffer);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color_buffer);
      glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_buffer);
      const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
      if (status != GL_FRAMEBUFFER_COMPLETE) {
        framebuffer_scale = 0;
        fail(ErrorKind::unsupported, "render: framebuffer object incomplete (status " + hex(status) + ")");
      }
      check_gl("creating the framebuffer object");
      framebuffer_scale = scale;
    }
    glBindFramebuffer(GL_FRAMEBUFFER, framebuffer);
    glViewport(0, 0, w, h);
  }
};

OffscreenRenderer::OffscreenRenderer(int width, int height) : state_(std::make_unique<State>()) {
  if (width < 1 || width > kMaxSize || height < 1 || height > kMaxSize)
    fail(ErrorKind::invalid_argument, "renderer: size " + std::to_string(width) + " x " + std::to_string(height) +
                                          " outside 1..4096");
  State& s = *state_;
  s.width = width;
  s.height = height;
  s.context = create_core_context(4, 5);
  if (!s.context) s.context = create_core_context(3, 3);
  if (!s.context) fail(ErrorKind::unsupported, "OSMesa: no OpenGL 4.5 or 3.3 core profile context");
  s.make_current();
  const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  s.version = version ? version : "";

  s.program = link_program(compile_shader(GL_VERTEX_SHADER, kVertexShader, "vertex"),
                           compile_shader(GL_FRAGMENT_SHADER, kFragmentShader, "fragment"));
  s.mvp_location = glGetUniformLocation(s.program, "mvp");
  s.view_location = glGetUniformLocation(s.program, "view");
  s.color_location = glGetUniformLocation(s.program, "base_color");
  s.ambient_location = glGetUniformLocation(s.program, "ambient");
  if (s.mvp_location < 0 || s.view_location < 0 || s.color_location < 0 || s.ambient_location < 0)
    fail(ErrorKind::unsupported, "the shader program lacks one of its uniforms");
  // A core profile draws nothing without a vertex array object; one serves every mesh.
  glGenVertexArrays(1, &s.vertex_array);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_CULL_FACE);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  check_gl("setting up the renderer");
  s.use_framebuffer(1);
}

OffscreenRenderer::~OffscreenRenderer() = default;

int OffscreenRenderer::width() const { return state_->width; }
int OffscreenRenderer::height() const { return state_->height; }
std::string OffscreenRenderer::gl_version() const { return state_->version; }

void OffscreenRenderer::resize(int width, int height) {
  if (width < 1 || width > kMaxSize || height < 1 || height > kMaxSize)
    fail(ErrorKind::invalid_argument, "renderer: size " + std::to_string(width) + " x " + std::to_string(height) +
                                          " outside 1..4096");
  State& s = *state_;
  if (width == s.width && height == s.height) return;
  s.width = width;
  s.height = height;
  s.framebuffer_scale = 0;  // the renderbuffers get the new size on the next use
}

Image OffscreenRenderer::render(const Camera& camera, const std::vector<DrawMesh>& meshes, const RenderOptions& options,
                                RenderStats* stats) {
  Box3 box;
  for (size_t i = 0; i < meshes.size(); ++i) {
    const DrawMesh& mesh = meshes[i];
    validate_mesh(mesh, i);
    if (mesh.triangle_count == 0) continue;
    for (uint32_t v = 0; v < mesh.vertices; ++v)
      box.add(Vec3f{mesh.positions[3 * size_t{v}], mesh.positions[3 * size_t{v} + 1], mesh.positions[3 * size_t{v} + 2]});
  }
  RenderStats local;
  RenderStats& st = stats ? *stats : local;
  st = RenderStats{};
  begin(camera, box, options);
  draw_valid(meshes, st);
  return finish(&st);
}

void OffscreenRenderer::begin(const Camera& camera, const Box3& clip_box, const RenderOptions& options) {
  State& s = *state_;
  s.in_frame = false;
  camera.validate();
  if (camera.width != s.width || camera.height != s.height)
    fail(ErrorKind::invalid_argument, "render: camera is " + std::to_string(camera.width) + " x " +
                                          std::to_string(camera.height) + ", the renderer " + std::to_string(s.width) +
                                          " x " + std::to_string(s.height));
  if (options.supersample != 1 && options.supersample != 2)
    fail(ErrorKind::invalid_argument, "render: supersample must be 1 or 2, not " + std::to_string(options.supersample));
  s.make_current();
  // Leftovers from someone else's use of GL on this context must not be blamed on this frame.
  while (glGetError() != GL_NO_ERROR) {
  }
  s.use_framebuffer(options.supersample);
  auto channel = [](float c) { return std::clamp(c, 0.0f, 1.0f); };
  glClearColor(channel(options.background[0]), channel(options.background[1]), channel(options.background[2]), 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  check_gl("clearing the framebuffer");
  s.options = options;
  s.has_range = !clip_box.empty();
  if (s.has_range) {
    double z_near = 0, z_far = 0;
    camera.clip_range(clip_box, z_near, z_far);
    s.view = camera.view();
    s.view_projection = camera.projection(z_near, z_far) * s.view;
  }
  s.in_frame = true;
}

Mat4 OffscreenRenderer::view_projection() const { return state_->view_projection; }

void OffscreenRenderer::draw(const std::vector<DrawMesh>& meshes, RenderStats* stats) {
  State& s = *state_;
  if (!s.in_frame) fail(ErrorKind::invalid_argument, "render: draw() outside a frame");
  for (size_t i = 0; i < meshes.size(); ++i) validate_mesh(meshes[i], i);
  RenderStats local;
  draw_valid(meshes, stats ? *stats : local);
}

void OffscreenRenderer::draw_valid(const std::vector<DrawMesh>& meshes, RenderStats& st) {
  State& s = *state_;
  s.make_current();

  auto start = std::chrono::steady_clock::now();
  FrameBuffers buffers;
  buffers.names.resize(meshes.size() * 3, 0);
  for (size_t i = 0; i < meshes.size(); ++i) {
    const DrawMesh& mesh = meshes[i];
    if (mesh.triangle_count == 0) continue;
    GLuint* names = &buffers.names[3 * i];
    glGenBuffers(3, names);
    const auto vertex_bytes = static_cast<GLsizeiptr>(size_t{mesh.vertices} * 3 * sizeof(float));
    glBindBuffer(GL_ARRAY_BUFFER, names[0]);
    glBufferData(GL_ARRAY_BUFFER, vertex_bytes, mesh.positions, GL_STREAM_DRAW);
    glBindBuffer(GL_ARRAY_BUFFER, names[1]);
    glBufferData(GL_ARRAY_BUFFER, vertex_bytes, mesh.normals, GL_STREAM_DRAW);
    glBindBuffer(GL_ARRAY_BUFFER, names[2]);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(size_t{mesh.triangle_count} * 3 * sizeof(uint32_t)),
                 mesh.triangles, GL_STREAM_DRAW);
  }
  check_gl("uploading the meshes");
  st.upload_seconds += seconds_since(start);

  start = std::chrono::steady_clock::now();
  if (s.has_range) {
    const std::array<float, 16> mvp = s.view_projection.to_float();
    const std::array<float, 16> view_f = s.view.to_float();
    glUseProgram(s.program);
    glUniformMatrix4fv(s.mvp_location, 1, GL_FALSE, mvp.data());
    glUniformMatrix4fv(s.view_location, 1, GL_FALSE, view_f.data());
    glUniform1f(s.ambient_location, kAmbient);
    glBindVertexArray(s.vertex_array);
    glEnableVertexAttribArray(0);
    glEnableVertexAttribArray(1);
    for (size_t i = 0; i < meshes.size(); ++i) {
      const DrawMesh& mesh = meshes[i];
      if (mesh.triangle_count == 0) continue;
      const GLuint* names = &buffers.names[3 * i];
      glBindBuffer(GL_ARRAY_BUFFER, names[0]);
      glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
      glBindBuffer(GL_ARRAY_BUFFER, names[1]);
      glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
      glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, names[2]);
      const std::array<float, 3> color = base_color(mesh, s.options.color_by);
      glUniform3fv(s.color_location, 1, color.data());
      glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(mesh.triangle_count * 3), GL_UNSIGNED_INT, nullptr);
      st.triangles += mesh.triangle_count;
    }
    glBindVertexArray(0);
  }
  glFinish();
  check_gl("drawing");
  st.draw_seconds += seconds_since(start);
}

OffscreenRenderer::DepthImage OffscreenRenderer::depth() {
  State& s = *state_;
  if (!s.in_frame) fail(ErrorKind::invalid_argument, "render: depth() outside a frame");
  s.make_current();
  DepthImage out;
  out.width = s.width * s.options.supersample;
  out.height = s.height * s.options.supersample;
  out.depth.resize(size_t(out.width) * size_t(out.height));
  glReadPixels(0, 0, out.width, out.height, GL_DEPTH_COMPONENT, GL_FLOAT, out.depth.data());
  check_gl("reading the depth buffer");
  return out;
}

Image OffscreenRenderer::finish(RenderStats* stats) {
  State& s = *state_;
  if (!s.in_frame) fail(ErrorKind::invalid_argument, "render: finish() outside a frame");
  s.in_frame = false;
  s.make_current();
  RenderStats local;
  RenderStats& st = stats ? *stats : local;
  const RenderOptions& options = s.options;
  auto start = std::chrono::steady_clock::now();
  const int scale = options.supersample;
  const size_t w = static_cast<size_t>(s.width), h = static_cast<size_t>(s.height);
  const size_t big_w = w * static_cast<size_t>(scale), big_h = h * static_cast<size_t>(scale);
  s.pixels.resize(big_w * big_h * 4);
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glReadPixels(0, 0, static_cast<GLsizei>(big_w), static_cast<GLsizei>(big_h), GL_RGBA, GL_UNSIGNED_BYTE,
               s.pixels.data());
  check_gl("reading the pixels back");

  Image image;
  image.width = s.width;
  image.height = s.height;
  image.rgba.resize(w * h * 4);
  // GL's rows run bottom-up; the image's top-down.
  if (scale == 1) {
    for (size_t y = 0; y < h; ++y)
      std::memcpy(&image.rgba[y * w * 4], &s.pixels[(h - 1 - y) * w * 4], w * 4);
  } else {
    for (size_t y = 0; y < h; ++y) {
      const uint8_t* row0 = &s.pixels[(big_h - 1 - 2 * y) * big_w * 4];
      const uint8_t* row1 = &s.pixels[(big_h - 2 - 2 * y) * big_w * 4];
      uint8_t* out = &image.rgba[y * w * 4];
      for (size_t x = 0; x < w; ++x)
        for (size_t c = 0; c < 4; ++c) {
          const size_t a = 8 * x + c, b = a + 4;
          const unsigned sum = unsigned{row0[a]} + row0[b] + row1[a] + row1[b];
          out[4 * x + c] = static_cast<uint8_t>((sum + 2) / 4);
        }
    }
  }
  st.readback_seconds += seconds_since(start);
  return image;
}

// PNG files ----------------------------------------------------------------------------------------

namespace {

struct PngWriteState {
  std::vector<uint8_t>* bytes = nullptr;
  char message[256] = "";
};

void on_png_error(png_structp png, png_const_charp message) {
  auto* state = static_cast<PngWriteState*>(png_get_error_ptr(png));
  std::snprintf(state->message, sizeof state->message, "%s", message);
  png_longjmp(png, 1);
}

void on_png_warning(png_structp, png_const_charp) {}  // a warning never makes the file wrong

void on_png_write(png_structp png, png_bytep data, size_t n) {
  auto* state = static_cast<PngWriteState*>(png_get_io_ptr(png));
  bool out_of_memory = false;
  try {
    state->bytes->insert(state->bytes->end(), data, data + n);
  } catch (const std::bad_alloc&) {
    out_of_memory = true;
  }
  // Outside the handler: png_error leaves by longjmp, which must not cross a live exception.
  if (out_of_memory) png_error(png, "out of memory");
}

void on_png_flush(png_structp) {}

// libpng reports errors by longjmp back here, so nothing in this function may own a resource with a
// destructor; the encoded bytes go to memory and reach the file outside it.
bool encode_png_into(const Image& image, int compression, PngWriteState& state) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &state, on_png_error, on_png_warning);
  if (!png) {
    std::snprintf(state.message, sizeof state.message, "cannot create the PNG writer");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    std::snprintf(state.message, sizeof state.message, "cannot create the PNG header");
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_set_write_fn(png, &state, on_png_write, on_png_flush);
  png_set_compression_level(png, compression);
  // At the fast levels, the Sub filter alone: libpng's adaptive choice of filter per row costs as
  // much as the deflate (1920 x 1080 renders at level 1: 65-94 ms -> 26-44 ms, files 5-11% larger).
  if (compression <= 3) png_set_filter(png, 0, compression == 0 ? PNG_FILTER_NONE : PNG_FILTER_SUB);
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  // The rows hold RGBA; libpng drops the fourth byte of each pixel.
  png_set_filler(png, 0, PNG_FILLER_AFTER);
  const size_t stride = static_cast<size_t>(image.width) * 4;
  for (size_t y = 0; y < static_cast<size_t>(image.height); ++y) png_write_row(png, &image.rgba[y * stride]);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

struct FileCloser {
  void operator()(FILE* f) const { std::fclose(f); }
};

struct PngImageGuard {
  png_image* image;
  ~PngImageGuard() { png_image_free(image); }
};

}  // namespace

namespace {

// Checks the image and the level; `where` names the output in errors.
std::vector<uint8_t> encode_checked(const Image& image, int compression, const std::string& where) {
  if (image.width < 1 || image.height < 1 ||
      image.rgba.size() != static_cast<size_t>(image.width) * static_cast<size_t>(image.height) * 4)
    fail(ErrorKind::invalid_argument, where + ": image of " + std::to_string(image.width) + " x " +
                                          std::to_string(image.height) + " pixels with " +
                                          std::to_string(image.rgba.size()) + " bytes of RGBA");
  if (compression < 0 || compression > 9)
    fail(ErrorKind::invalid_argument, where + ": PNG compression level " + std::to_string(compression) + " outside 0..9");
  std::vector<uint8_t> bytes;
  bytes.reserve(image.rgba.size() / 4 + 1024);
  PngWriteState state;
  state.bytes = &bytes;
  if (!encode_png_into(image, compression, state)) fail(ErrorKind::io, where + ": PNG encoding failed: " + state.message);
  return bytes;
}

}  // namespace

void write_png(const std::string& path, const Image& image, int compression) {
  const std::vector<uint8_t> bytes = encode_checked(image, compression, path);
  AtomicOutputFile out(path);
  out.write(bytes.data(), bytes.size());
  out.commit();
}

std::vector<uint8_t> encode_png(const Image& image, int compression) { return encode_checked(image, compression, "PNG"); }

namespace {

// Far beyond any frame this project writes; keeps a hostile header from asking for gigabytes.
constexpr uint64_t kMaxPngPixels = uint64_t{1} << 28;

// Finishes a read begun on `png` (the guard frees it however this ends).
Image finish_png_read(png_image& png, const std::string& where) {
  if (uint64_t{png.width} * png.height > kMaxPngPixels || png.width > INT_MAX || png.height > INT_MAX)
    fail(ErrorKind::resource, where + ": PNG of " + std::to_string(png.width) + " x " + std::to_string(png.height) +
                                  " pixels is too large");
  png.format = PNG_FORMAT_RGBA;
  Image image;
  image.width = static_cast<int>(png.width);
  image.height = static_cast<int>(png.height);
  image.rgba.resize(static_cast<size_t>(png.width) * png.height * 4);
  if (!png_image_finish_read(&png, nullptr, image.rgba.data(), 0, nullptr))
    fail(ErrorKind::format, where + ": PNG decoding failed: " + png.message);
  return image;
}

}  // namespace

Image read_png(const std::string& path) {
  std::unique_ptr<FILE, FileCloser> file(std::fopen(path.c_str(), "rb"));
  if (!file) fail_errno(path, "cannot open");
  png_image png;
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  PngImageGuard guard{&png};
  if (!png_image_begin_read_from_stdio(&png, file.get()))
    fail(ErrorKind::format, path + ": not a readable PNG: " + png.message);
  return finish_png_read(png, path);
}

Image decode_png(const uint8_t* data, size_t size, const std::string& where) {
  png_image png;
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  PngImageGuard guard{&png};
  if (!png_image_begin_read_from_memory(&png, data, size)) fail(ErrorKind::format, where + ": not a readable PNG: " + png.message);
  return finish_png_read(png, where);
}

}  // namespace ooc::renderer
