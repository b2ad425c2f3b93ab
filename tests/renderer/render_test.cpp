#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <vector>

#include "ooc/error.h"
#include "renderer/camera.h"
#include "renderer/render.h"
#include "tests/test_support.h"

namespace ooc::renderer {
namespace {

constexpr double kPi = 3.14159265358979323846;
using Rgb = std::array<int, 3>;

// Geometry owned by the test; draw() views it as a DrawMesh.
struct TestMesh {
  std::vector<float> positions, normals;
  std::vector<uint32_t> triangles;

  DrawMesh draw(uint32_t tile = 0, int level = 0) const {
    DrawMesh m;
    m.positions = positions.data();
    m.normals = normals.data();
    m.vertices = static_cast<uint32_t>(positions.size() / 3);
    m.triangles = triangles.data();
    m.triangle_count = static_cast<uint32_t>(triangles.size() / 3);
    m.tile = tile;
    m.level = level;
    return m;
  }
  Vec3d vertex(uint32_t i) const { return {positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]}; }
  Box3 box() const {
    Box3 b;
    for (uint32_t i = 0; i < positions.size() / 3; ++i) b.add(vertex(i));
    return b;
  }
  void add_vertex(const Vec3d& p, const Vec3d& n) {
    for (int k = 0; k < 3; ++k) {
      positions.push_back(static_cast<float>(p[k]));
      normals.push_back(static_cast<float>(n[k]));
    }
  }
};

// A UV sphere: stacks x slices quads, the pole rows as single triangles, wound counter-clockwise seen
// from outside.
TestMesh uv_sphere(const Vec3d& center, double radius, int stacks = 50, int slices = 50) {
  TestMesh m;
  for (int i = 0; i <= stacks; ++i) {
    const double theta = kPi * i / stacks;
    for (int j = 0; j <= slices; ++j) {
      const double phi = 2 * kPi * j / slices;
      const Vec3d n{std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi)};
      m.add_vertex(center + n * radius, n);
    }
  }
  auto add_triangle = [&](uint32_t a, uint32_t b, uint32_t c) {
    const Vec3d pa = m.vertex(a), pb = m.vertex(b), pc = m.vertex(c);
    const Vec3d outward = (pa + pb + pc) / 3.0 - center;
    if (dot(cross(pb - pa, pc - pa), outward) < 0) std::swap(b, c);
    m.triangles.insert(m.triangles.end(), {a, b, c});
  };
  const auto row = static_cast<uint32_t>(slices + 1);
  for (int i = 0; i < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      const uint32_t a = static_cast<uint32_t>(i) * row + static_cast<uint32_t>(j), b = a + row;
      if (i != 0) add_triangle(a, b, a + 1);
      if (i != stacks - 1) add_triangle(a + 1, b, b + 1);
    }
  return m;
}

// One triangle facing +z (towards a camera on the +z axis).
TestMesh triangle(const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  TestMesh m;
  const Vec3d n = normalized(cross(b - a, c - a));
  for (const Vec3d& p : {a, b, c}) m.add_vertex(p, n);
  m.triangles = {0, 1, 2};
  return m;
}

Camera front_camera(int width, int height, double distance = 5) {
  Camera c;
  c.eye = {0, 0, distance};
  c.target = {0, 0, 0};
  c.up = {0, 1, 0};
  c.fov_y_degrees = 45;
  c.width = width;
  c.height = height;
  return c;
}

Rgb pixel(const Image& image, int x, int y) {
  const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(image.width) + static_cast<size_t>(x)) * 4;
  return {image.rgba[i], image.rgba[i + 1], image.rgba[i + 2]};
}
Rgb centre_pixel(const Image& image) { return pixel(image, image.width / 2, image.height / 2); }
int difference(const Rgb& a, const Rgb& b) {
  return std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
}

const Rgb kWhite{255, 255, 255};
bool is_background(const Image& image, int x, int y, const Rgb& background = kWhite) {
  return difference(pixel(image, x, y), background) <= 1;
}
// Non-background pixels in rows [y0, y1).
int64_t foreground_pixels(const Image& image, int y0, int y1, const Rgb& background = kWhite) {
  int64_t n = 0;
  for (int y = y0; y < y1; ++y)
    for (int x = 0; x < image.width; ++x) n += is_background(image, x, y, background) ? 0 : 1;
  return n;
}
double foreground_share(const Image& image) {
  return double(foreground_pixels(image, 0, image.height)) / (double(image.width) * image.height);
}

TEST(Render, ContextIsACoreProfile) {
  OffscreenRenderer renderer(64, 48);
  const std::string version = renderer.gl_version();
  std::cout << "GL_VERSION: " << version << "\n";
  EXPECT_TRUE(version.rfind("4.5", 0) == 0 || version.rfind("3.3", 0) == 0) << version;
  EXPECT_EQ(renderer.width(), 64);
  EXPECT_EQ(renderer.height(), 48);
}

TEST(Render, SphereCoversItsProjectedDisc) {
  const TestMesh sphere = uv_sphere({0, 0, 0}, 1);
  ASSERT_EQ(sphere.triangles.size() / 3, 4900u);
  const Camera camera = Camera::fit(sphere.box(), {0, 0, -1}, {0, 1, 0}, 45, 320, 240);
  OffscreenRenderer renderer(320, 240);
  RenderStats stats;
  const Image image = renderer.render(camera, {sphere.draw()}, RenderOptions{}, &stats);
  ASSERT_EQ(image.width, 320);
  ASSERT_EQ(image.height, 240);
  ASSERT_EQ(image.rgba.size(), size_t{320} * 240 * 4);
  EXPECT_EQ(stats.triangles, 4900u);
  std::cout << "sphere 320x240: upload " << stats.upload_seconds * 1e3 << " ms, draw " << stats.draw_seconds * 1e3
            << " ms, readback " << stats.readback_seconds * 1e3 << " ms\n";

  // The sphere's angular radius against the half field of view gives the disc's radius in pixels.
  const double distance = length(camera.eye);
  const double disc_radius =
      std::tan(std::asin(1 / distance)) / std::tan(camera.fov_y_degrees * kPi / 360) * (camera.height / 2.0);
  const double expected = kPi * disc_radius * disc_radius / (320.0 * 240.0);
  const double share = foreground_share(image);
  EXPECT_NEAR(share, expected, 0.2 * expected) << "disc radius " << disc_radius << " px";

  // Centred on the image, and lit: the middle is brighter than the rim.
  double sx = 0, sy = 0, n = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (!is_background(image, x, y)) {
        sx += x;
        sy += y;
        n += 1;
      }
  ASSERT_GT(n, 0);
  EXPECT_NEAR(sx / n, 159.5, 2);
  EXPECT_NEAR(sy / n, 119.5, 2);
  const Rgb middle = centre_pixel(image);
  const Rgb rim = pixel(image, 160 - static_cast<int>(disc_radius) + 3, 120);
  EXPECT_GT(middle[0], rim[0] + 40);
}

TEST(Render, ImageIsUpright) {
  // The sphere spans y in [0.5, 2.5] and the camera looks at the origin: it belongs in the top half.
  const TestMesh sphere = uv_sphere({0, 1.5, 0}, 1);
  OffscreenRenderer renderer(320, 240);
  RenderOptions options;
  options.background = {0.2f, 0.4f, 0.6f};
  const Rgb background{51, 102, 153};
  const Image image = renderer.render(front_camera(320, 240, 8), {sphere.draw()}, options);
  EXPECT_EQ(difference(pixel(image, 0, 0), background), 0);
  EXPECT_EQ(difference(pixel(image, 319, 239), background), 0);
  const int64_t top = foreground_pixels(image, 0, 120, background);
  const int64_t bottom = foreground_pixels(image, 120, 240, background);
  EXPECT_GT(top, 2000);
  EXPECT_EQ(bottom, 0);
}

TEST(Render, NearerTriangleWinsWhicheverIsDrawnFirst) {
  const TestMesh far_triangle = triangle({-1, -1, 0}, {1, -1, 0}, {0, 1, 0});
  const TestMesh near_triangle = triangle({-0.8, -0.9, 0.5}, {0.9, -0.7, 0.5}, {0, 0.8, 0.5});
  OffscreenRenderer renderer(64, 64);
  const Camera camera = front_camera(64, 64);
  RenderOptions options;
  options.color_by = ColorBy::tile;
  const DrawMesh far_mesh = far_triangle.draw(1), near_mesh = near_triangle.draw(2);
  const Rgb near_alone = centre_pixel(renderer.render(camera, {near_mesh}, options));
  const Rgb far_alone = centre_pixel(renderer.render(camera, {far_mesh}, options));
  ASSERT_GT(difference(near_alone, far_alone), 30) << "tiles 1 and 2 must get different palette colours";
  ASSERT_GT(difference(near_alone, kWhite), 30);
  EXPECT_LE(difference(centre_pixel(renderer.render(camera, {far_mesh, near_mesh}, options)), near_alone), 1);
  EXPECT_LE(difference(centre_pixel(renderer.render(camera, {near_mesh, far_mesh}, options)), near_alone), 1);
}

TEST(Render, ColorByLevelSeparatesLevels) {
  // Two mirror-image triangles left and right of the centre: lit alike, so only the colour mode differs.
  const TestMesh left = triangle({-1.8, -0.8, 0}, {-0.2, -0.8, 0}, {-1.0, 0.8, 0});
  const TestMesh right = triangle({0.2, -0.8, 0}, {1.8, -0.8, 0}, {1.0, 0.8, 0});
  OffscreenRenderer renderer(128, 64);
  const Camera camera = front_camera(128, 64);
  const std::vector<DrawMesh> meshes{left.draw(7, 0), right.draw(7, 1)};
  // At distance 5 a world unit spans 32 / (5 tan 22.5 deg) = 15.5 pixels: the triangles' centroids,
  // (-1, -0.27) and (1, -0.27), land on pixels (48, 36) and (79, 36), symmetric about column 63.5.
  auto probes = [](const Image& image) { return std::array<Rgb, 2>{pixel(image, 48, 36), pixel(image, 79, 36)}; };
  RenderOptions options;
  const auto grey = probes(renderer.render(camera, meshes, options));
  ASSERT_GT(difference(grey[0], kWhite), 30) << "the probe misses the triangle";
  EXPECT_LE(difference(grey[0], grey[1]), 2);
  options.color_by = ColorBy::level;
  const auto by_level = probes(renderer.render(camera, meshes, options));
  EXPECT_GT(difference(by_level[0], by_level[1]), 30);
  EXPECT_GT(difference(by_level[0], grey[0]), 30);
  // The same tile id at the same level looks the same under ColorBy::tile.
  options.color_by = ColorBy::tile;
  const auto by_tile = probes(renderer.render(camera, meshes, options));
  EXPECT_LE(difference(by_tile[0], by_tile[1]), 2);
}

TEST(Render, PngRoundTripKeepsPixels) {
  test::ScratchDir dir;
  Image image;
  image.width = 37;
  image.height = 23;
  image.rgba.resize(size_t{37} * 23 * 4);
  uint32_t seed = 12345;
  for (uint8_t& b : image.rgba) {
    seed = seed * 1664525u + 1013904223u;
    b = static_cast<uint8_t>(seed >> 24);
  }
  for (int level : {0, 1, 9}) {
    const std::string path = dir.file("frame" + std::to_string(level) + ".png");
    write_png(path, image, level);
    const Image back = read_png(path);
    ASSERT_EQ(back.width, image.width);
    ASSERT_EQ(back.height, image.height);
    ASSERT_EQ(back.rgba.size(), image.rgba.size());
    size_t mismatches = 0;
    for (size_t i = 0; i < image.rgba.size(); i += 4) {
      for (size_t c = 0; c < 3; ++c) mismatches += back.rgba[i + c] != image.rgba[i + c] ? 1 : 0;
      mismatches += back.rgba[i + 3] != 255 ? 1 : 0;  // alpha is dropped, so it reads back opaque
    }
    EXPECT_EQ(mismatches, 0u) << "level " << level;
  }

  // A rendered frame too, upright on both sides.
  const TestMesh sphere = uv_sphere({0, 1.5, 0}, 1, 20, 20);
  OffscreenRenderer renderer(80, 60);
  const Image frame = renderer.render(front_camera(80, 60, 8), {sphere.draw()}, RenderOptions{});
  write_png(dir.file("frame.png"), frame, 1);
  const Image frame_back = read_png(dir.file("frame.png"));
  EXPECT_EQ(frame_back.rgba, frame.rgba);

  const std::string missing = dir.file("missing/frame.png");
  const auto before = test::list_dir(dir.path());
  EXPECT_THROW(write_png(missing, image), ooc::Error);
  EXPECT_FALSE(test::file_exists(missing));
  EXPECT_FALSE(test::file_exists(dir.file("missing")));
  EXPECT_EQ(test::list_dir(dir.path()), before);
  EXPECT_THROW(write_png(dir.file("bad.png"), image, 10), ooc::Error);
  EXPECT_THROW(read_png(dir.file("absent.png")), ooc::Error);
  test::write_bytes(dir.file("junk.png"), "not a png at all");
  EXPECT_THROW(read_png(dir.file("junk.png")), ooc::Error);
}

TEST(Render, SupersampleSmoothsOnlyEdges) {
  const TestMesh sphere = uv_sphere({0, 0, 0}, 1);
  const Camera camera = Camera::fit(sphere.box(), {0, 0, -1}, {0, 1, 0}, 45, 320, 240);
  OffscreenRenderer renderer(320, 240);
  RenderOptions options;
  const Image plain = renderer.render(camera, {sphere.draw()}, options);
  options.supersample = 2;
  RenderStats stats;
  const Image smooth = renderer.render(camera, {sphere.draw()}, options, &stats);
  ASSERT_EQ(smooth.width, 320);
  ASSERT_EQ(smooth.height, 240);
  ASSERT_EQ(smooth.rgba.size(), plain.rgba.size());
  std::cout << "sphere 320x240 supersampled: draw " << stats.draw_seconds * 1e3 << " ms, readback "
            << stats.readback_seconds * 1e3 << " ms\n";
  EXPECT_NEAR(foreground_share(smooth), foreground_share(plain), 0.05 * foreground_share(plain));

  // Where the two differ much, the silhouette runs through the pixel's neighbourhood.
  int edge_pixels = 0, interior_pixels = 0;
  for (int y = 1; y + 1 < plain.height; ++y)
    for (int x = 1; x + 1 < plain.width; ++x) {
      if (difference(pixel(plain, x, y), pixel(smooth, x, y)) <= 24) continue;
      bool background = false, foreground = false;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) (is_background(plain, x + dx, y + dy) ? background : foreground) = true;
      (background && foreground ? edge_pixels : interior_pixels) += 1;
    }
  EXPECT_EQ(interior_pixels, 0);
  EXPECT_GT(edge_pixels, 50) << "supersampling changed no edge";

  // The same view at twice the size, averaged here over 2 x 2 blocks, samples the same points.
  Camera large_camera = camera;
  large_camera.width = 640;
  large_camera.height = 480;
  OffscreenRenderer large_renderer(640, 480);
  const Image large = large_renderer.render(large_camera, {sphere.draw()}, RenderOptions{});
  int worst = 0;
  for (int y = 0; y < smooth.height; ++y)
    for (int x = 0; x < smooth.width; ++x) {
      Rgb average{};
      for (int c = 0; c < 3; ++c)
        average[c] = (pixel(large, 2 * x, 2 * y)[c] + pixel(large, 2 * x + 1, 2 * y)[c] +
                      pixel(large, 2 * x, 2 * y + 1)[c] + pixel(large, 2 * x + 1, 2 * y + 1)[c] + 2) / 4;
      worst = std::max(worst, difference(average, pixel(smooth, x, y)));
    }
  EXPECT_LE(worst, 2);
}

TEST(Render, RenderersTakeTurnsOnOneThread) {
  const TestMesh sphere = uv_sphere({0, 0, 0}, 1, 20, 20);
  OffscreenRenderer a(96, 64), b(64, 96);
  const Camera camera_a = Camera::fit(sphere.box(), {0, 0, -1}, {0, 1, 0}, 45, 96, 64);
  const Camera camera_b = Camera::fit(sphere.box(), {1, 0, 0}, {0, 1, 0}, 45, 64, 96);
  const Image first = a.render(camera_a, {sphere.draw()}, RenderOptions{});
  const Image other = b.render(camera_b, {sphere.draw()}, RenderOptions{});
  EXPECT_EQ(other.width, 64);
  EXPECT_GT(foreground_share(other), 0.05);
  EXPECT_EQ(a.render(camera_a, {sphere.draw()}, RenderOptions{}).rgba, first.rgba);
}

TEST(Render, BadArgumentsThrow) {
  EXPECT_THROW(OffscreenRenderer(0, 240), ooc::Error);
  EXPECT_THROW(OffscreenRenderer(5000, 240), ooc::Error);
  EXPECT_THROW(OffscreenRenderer(320, 0), ooc::Error);
  EXPECT_THROW(OffscreenRenderer(320, 5000), ooc::Error);

  OffscreenRenderer renderer(160, 120);
  const TestMesh sphere = uv_sphere({0, 0, 0}, 1, 10, 10);
  EXPECT_THROW(renderer.render(front_camera(320, 240), {sphere.draw()}, RenderOptions{}), ooc::Error);
  RenderOptions three;
  three.supersample = 3;
  EXPECT_THROW(renderer.render(front_camera(160, 120), {sphere.draw()}, three), ooc::Error);
  TestMesh broken = sphere;
  broken.triangles[4] = static_cast<uint32_t>(broken.positions.size() / 3);
  EXPECT_THROW(renderer.render(front_camera(160, 120), {broken.draw()}, RenderOptions{}), ooc::Error);
  // Still usable after the refusals.
  EXPECT_GT(foreground_share(renderer.render(front_camera(160, 120), {sphere.draw()}, RenderOptions{})), 0.01);

  EXPECT_EQ(parse_color_by("none"), ColorBy::none);
  EXPECT_EQ(parse_color_by("tile"), ColorBy::tile);
  EXPECT_EQ(parse_color_by("level"), ColorBy::level);
  try {
    parse_color_by("x");
    ADD_FAILURE() << "parse_color_by(\"x\") did not throw";
  } catch (const ooc::Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::invalid_argument);
    EXPECT_NE(std::string(e.what()).find("\"x\""), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ooc::renderer
