// The batch decoders against codec::decode_model: the C++ path gives the same welded model bit for bit,
// the OpenCL path the same positions within 1e-6 of the diagonal, both crack-free with tiles at mixed
// levels, on a synthetic sphere and on every public mesh.
#include <cmath>
#include <map>
#include <set>

#include "codec/model_coder.h"
#include "codec/model_remesh.h"
#include "kernels/batch_decoder.h"
#include "ooc/error.h"
#include "ooc/mesh_stats.h"
#include "partition/partition.h"
#include "renderer/frame.h"
#include "tests/partition_support.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

using kernels::BatchPlan;
using kernels::TileGeometry;

std::string build_container(const std::string& input, const ScratchDir& dir, uint32_t patch_faces, int levels,
                            codec::Quantizer quantizer = codec::Quantizer::scalar) {
  const auto part = partition_of(input, dir, patch_faces);
  codec::ModelCodeOptions o;
  o.remesh.levels = levels;
  o.temp_dir = dir.path();
  o.quality = 80;
  o.quantizer = quantizer;
  const std::string path = dir.file(quantizer == codec::Quantizer::lattice ? "lattice.ooc" : "m.ooc");
  codec::code_model(*part, o, path);
  return path;
}

// (tile, level) for every tile: all at `level`, or (level < 0) mixed levels from a seed.
std::vector<std::pair<uint32_t, int>> choose(const Container& c, int level, uint32_t seed = 0) {
  std::vector<std::pair<uint32_t, int>> out;
  for (uint32_t t = 0; t < c.index().tiles.size(); ++t) out.push_back({t, level >= 0 ? level : static_cast<int>((t * 7 + seed * 3) % 5)});
  return out;
}

codec::DecodedModel reference(const Container& c, const std::vector<std::pair<uint32_t, int>>& tiles) {
  codec::DecodeOptions o;
  std::map<uint32_t, int> level;
  for (auto [t, k] : tiles) level[t] = k;
  o.tile_bytes = [&](uint32_t t, const TileEntry& e) -> uint64_t {
    return e.level_end[static_cast<size_t>(std::clamp(level[t], 0, e.levels()))];
  };
  return codec::decode_model(c, o);
}

double largest_difference(const std::vector<TileGeometry>& a, const std::vector<TileGeometry>& b) {
  double worst = 0;
  for (size_t t = 0; t < a.size(); ++t) {
    EXPECT_EQ(a[t].positions.size(), b[t].positions.size());
    EXPECT_EQ(a[t].triangles, b[t].triangles);
    for (size_t i = 0; i < std::min(a[t].positions.size(), b[t].positions.size()); ++i)
      worst = std::max(worst, std::fabs(double(a[t].positions[i]) - double(b[t].positions[i])));
  }
  return worst;
}

// Same bytes of the two welded meshes (positions and triangles).
void expect_identical(const TriangleMesh& a, const TriangleMesh& b) {
  ASSERT_EQ(a.positions.size(), b.positions.size());
  ASSERT_EQ(a.triangles.size(), b.triangles.size());
  size_t differing = 0;
  for (size_t i = 0; i < a.positions.size(); ++i) differing += !(a.positions[i].x == b.positions[i].x && a.positions[i].y == b.positions[i].y &&
                                                                  a.positions[i].z == b.positions[i].z);
  EXPECT_EQ(differing, 0u);
  EXPECT_TRUE(a.triangles == b.triangles);
}

// With either quantizer (the lattice one's container must decode differently from the scalar one's,
// so that its paths are the ones tested).
TEST(BatchDecoder, CppPathIsDecodeModelBitForBitAndOpenClAgrees) {
  ScratchDir dir;
  const std::string sphere = synthetic_sphere(dir, 40000);
  std::vector<Vec3f> finest_scalar;
  for (const codec::Quantizer quantizer : {codec::Quantizer::scalar, codec::Quantizer::lattice}) {
  SCOPED_TRACE(quantizer == codec::Quantizer::lattice ? "lattice quantizer" : "scalar quantizer");
  const auto container = Container::open(build_container(sphere, dir, 4000, 3, quantizer));
  const double diagonal = container->index().box.diagonal();
  const auto params = codec::container_params(*container);
  const auto cl = kernels::Context::open();
  // One decoder for every plan below, the largest first: its scratch buffers, kept between calls, hold
  // the previous plan's values when the next one starts.
  const kernels::OpenClBatchDecoder gpu(*cl);
  // Both ways of summing the normals, whichever the device picks: the same bits.
  const kernels::OpenClBatchDecoder per_vertex(*cl, kernels::OpenClBatchDecoder::Normals::per_vertex);
  const kernels::OpenClBatchDecoder per_tile(*cl, kernels::OpenClBatchDecoder::Normals::per_tile);
  for (int mode = 0; mode < 4; ++mode) {
    const auto tiles = choose(*container, mode == 0 ? 3 : mode == 1 ? 0 : -1, static_cast<uint32_t>(mode));
    const BatchPlan plan = BatchPlan::build(kernels::read_requests(*container, tiles), params, container->path());
    const auto cpu = kernels::decode_batch_cpu(plan);
    const TriangleMesh welded = kernels::weld_geometry(plan, cpu);
    expect_identical(welded, reference(*container, tiles).mesh);
    if (mode == 0 && quantizer == codec::Quantizer::scalar) finest_scalar = welded.positions;
    if (mode == 0 && quantizer == codec::Quantizer::lattice) {
      ASSERT_EQ(welded.positions.size(), finest_scalar.size());
      size_t moved = 0;
      for (size_t v = 0; v < finest_scalar.size(); ++v) moved += !(welded.positions[v] == finest_scalar[v]);
      EXPECT_GT(moved, finest_scalar.size() / 2);
    }
    const MeshStatistics st = compute_mesh_statistics(welded);
    EXPECT_EQ(st.non_manifold_edges, 0u) << "mode " << mode;
    if (mode < 2) {
      EXPECT_EQ(st.boundary_edges, 0u) << "mode " << mode;  // one level everywhere: closed
    }
    const auto device = gpu.decode(plan);
    EXPECT_LE(largest_difference(cpu, device), 1e-6 * diagonal) << "mode " << mode;
    // The normals: the same sums in the same order on every path, so the same bits wherever the
    // positions are (a device that rounds differently may move positions within the bound above).
    ASSERT_EQ(cpu.size(), device.size());
    size_t compared = 0;
    for (size_t t = 0; t < device.size(); ++t) {
      if (!(cpu[t].positions == device[t].positions)) continue;
      ++compared;
      size_t differing = 0;
      for (size_t i = 0; i < std::min(cpu[t].normals.size(), device[t].normals.size()); ++i) differing += !(cpu[t].normals[i] == device[t].normals[i]);
      EXPECT_EQ(differing, 0u) << "mode " << mode << ", tile " << t;
    }
    if (cl->info().platform.find("Portable Computing Language") != std::string::npos) {
      EXPECT_EQ(compared, device.size()) << "mode " << mode;  // PoCL: the same positions
    }
    for (const auto& other : {per_vertex.decode(plan), per_tile.decode(plan)}) {
      ASSERT_EQ(other.size(), device.size());
      for (size_t t = 0; t < device.size(); ++t) {
        EXPECT_TRUE(other[t].positions == device[t].positions) << "mode " << mode << ", tile " << t;
        EXPECT_TRUE(other[t].normals == device[t].normals) << "mode " << mode << ", tile " << t;
      }
    }
    // Crack-free on the device too: welding gives the same connectivity as the C++ path's.
    const TriangleMesh device_welded = kernels::weld_geometry(plan, device);
    EXPECT_EQ(device_welded.positions.size(), welded.positions.size()) << "mode " << mode;
    EXPECT_EQ(compute_mesh_statistics(device_welded).boundary_edges, st.boundary_edges) << "mode " << mode;
    // Unit normals that face outwards on the sphere (centred at the origin).
    size_t outward = 0, total = 0;
    for (const TileGeometry& g : device)
      for (size_t v = 0; v < g.normals.size() / 3; ++v, ++total) {
        const Vec3d n(g.normals[3 * v], g.normals[3 * v + 1], g.normals[3 * v + 2]);
        const Vec3d p(g.positions[3 * v], g.positions[3 * v + 1], g.positions[3 * v + 2]);
        EXPECT_NEAR(length(n), 1.0, 1e-5);
        outward += dot(n, p - container->index().box.center()) > 0;
      }
    EXPECT_GT(outward, total * 99 / 100) << "mode " << mode;
  }
  }
}

// A selection decoded in several batches (as ooc-extract bounds its memory) gives the same model: the
// neighbours' levels cross the batches.
TEST(BatchDecoder, SeveralBatchesMatchOne) {
  ScratchDir dir;
  const auto container = Container::open(build_container(synthetic_sphere(dir, 40000), dir, 4000, 3));
  const auto params = codec::container_params(*container);
  const auto tiles = choose(*container, -1, 2);
  const size_t half = tiles.size() / 2;
  const std::vector<std::pair<uint32_t, int>> first(tiles.begin(), tiles.begin() + static_cast<std::ptrdiff_t>(half)),
      second(tiles.begin() + static_cast<std::ptrdiff_t>(half), tiles.end());
  const BatchPlan a = BatchPlan::build(kernels::read_requests(*container, first, tiles), params, container->path());
  const BatchPlan b = BatchPlan::build(kernels::read_requests(*container, second, tiles), params, container->path());
  auto ga = kernels::decode_batch_cpu(a), gb = kernels::decode_batch_cpu(b);
  std::vector<codec::SemiRegularMesh> meshes;
  std::vector<int> levels;
  for (const auto* part : {&a, &b}) {
    const auto& g = part == &a ? ga : gb;
    for (size_t t = 0; t < part->meshes.size(); ++t) {
      meshes.push_back(kernels::with_positions(part->meshes[t], g[t]));
      levels.push_back(part->shown_level[t]);
    }
  }
  std::vector<const codec::SemiRegularMesh*> pointers;
  for (const auto& m : meshes) pointers.push_back(&m);
  expect_identical(codec::weld_meshes(pointers, levels), reference(*container, tiles).mesh);
  // Without the neighbours' levels the seams across the two batches would not be fixed.
  const BatchPlan alone = BatchPlan::build(kernels::read_requests(*container, first), params, container->path());
  EXPECT_LT(alone.seams.size(), a.seams.size());
}

TEST(BatchDecoder, ASubsetOfTilesAndPrefixesDecode) {
  ScratchDir dir;
  const auto container = Container::open(build_container(synthetic_sphere(dir, 20000), dir, 3000, 2));
  const auto params = codec::container_params(*container);
  // Every other tile, a neighbour missing from the batch leaves its seams alone.
  std::vector<std::pair<uint32_t, int>> tiles;
  for (uint32_t t = 0; t < container->index().tiles.size(); t += 2) tiles.push_back({t, 1 + static_cast<int>(t % 2)});
  auto requests = kernels::read_requests(*container, tiles);
  // A request cut inside its level shows that level partly, as decode_tile does.
  const TileEntry& e = container->index().tiles[tiles[0].first];
  requests[0].bytes = container->read_prefix(tiles[0].first, (e.level_end[0] + e.level_end[1]) / 2);
  requests[0].max_level = 2;
  const BatchPlan plan = BatchPlan::build(requests, params, container->path());
  EXPECT_EQ(plan.complete_levels[0], 0);
  EXPECT_EQ(plan.shown_level[0], 1);
  const auto cpu = kernels::decode_batch_cpu(plan);
  const auto cl = kernels::Context::open();
  const auto device = kernels::OpenClBatchDecoder(*cl).decode(plan);
  EXPECT_LE(largest_difference(cpu, device), 1e-6 * container->index().box.diagonal());
  for (size_t i = 0; i < requests.size(); ++i) {
    codec::DecodedTile d;
    ASSERT_TRUE(codec::decode_tile(requests[i].bytes, params, requests[i].max_level, d, nullptr));
    ASSERT_EQ(cpu[i].positions.size(), 3 * d.mesh.positions.size());
  }
  // A corrupt request is a clear error naming the tile.
  requests[1].bytes.resize(3);
  try {
    BatchPlan::build(requests, params, "model.ooc");
    ADD_FAILURE() << "a truncated tile was accepted";
  } catch (const Error& e2) {
    EXPECT_NE(std::string(e2.what()).find("model.ooc: tile " + std::to_string(requests[1].tile)), std::string::npos) << e2.what();
  }
}

// Rendered, a closed model with neighbouring tiles at mixed levels shows no background inside its
// silhouette: every background pixel connects to the image border.
TEST(BatchDecoder, MixedLevelsRenderWithoutCracks) {
  ScratchDir dir;
  const auto container = Container::open(build_container(synthetic_sphere(dir, 40000), dir, 2000, 3));
  const auto params = codec::container_params(*container);
  const Box3 box = container->index().box;
  renderer::OffscreenRenderer r(480, 360);
  for (uint32_t seed = 0; seed < 3; ++seed) {
    const BatchPlan plan = BatchPlan::build(kernels::read_requests(*container, choose(*container, -1, seed)), params, container->path());
    EXPECT_GT(std::set<int>(plan.shown_level.begin(), plan.shown_level.end()).size(), 2u);
    const auto tiles = kernels::decode_batch_cpu(plan);
    const std::vector<renderer::DrawMesh> draw = renderer::draw_meshes(tiles);
    for (int view = 0; view < 4; ++view) {
      const renderer::Camera camera = renderer::Camera::orbit(box, view, 4, {0, 1, 0}, 30, 480, 360);
      const renderer::Image image = r.render(camera, draw, {});
      const int w = image.width, h = image.height;
      auto background = [&](int x, int y) {
        const size_t i = 4 * (size_t(y) * size_t(w) + size_t(x));
        return image.rgba[i] == 255 && image.rgba[i + 1] == 255 && image.rgba[i + 2] == 255;
      };
      std::vector<uint8_t> outside(size_t(w) * size_t(h), 0);
      std::vector<std::pair<int, int>> stack;
      for (int x = 0; x < w; ++x) stack.insert(stack.end(), {{x, 0}, {x, h - 1}});
      for (int y = 0; y < h; ++y) stack.insert(stack.end(), {{0, y}, {w - 1, y}});
      size_t object = 0;
      while (!stack.empty()) {
        const auto [x, y] = stack.back();
        stack.pop_back();
        if (x < 0 || y < 0 || x >= w || y >= h || outside[size_t(y) * size_t(w) + size_t(x)] || !background(x, y)) continue;
        outside[size_t(y) * size_t(w) + size_t(x)] = 1;
        stack.insert(stack.end(), {{x + 1, y}, {x - 1, y}, {x, y + 1}, {x, y - 1}});
      }
      size_t holes = 0;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          if (!background(x, y)) ++object;
          else if (!outside[size_t(y) * size_t(w) + size_t(x)]) ++holes;
        }
      EXPECT_GT(object, size_t(w) * size_t(h) / 20) << "the model is in view";
      EXPECT_EQ(holes, 0u) << "seed " << seed << " view " << view;
    }
  }
}

class BatchDecoderShared : public ::testing::TestWithParam<const char*> {};

TEST_P(BatchDecoderShared, OpenClMatchesTheCppPath) {
  OOC_SHARED_MESH(path, GetParam());
  ScratchDir dir;
  const auto container = Container::open(build_container(path, dir, 20000, 3));
  const auto params = codec::container_params(*container);
  const auto cl = kernels::Context::open();
  const kernels::OpenClBatchDecoder gpu(*cl);
  for (int level : {3, -1}) {
    const BatchPlan plan = BatchPlan::build(kernels::read_requests(*container, choose(*container, level, 1)), params, container->path());
    const auto cpu = kernels::decode_batch_cpu(plan);
    EXPECT_LE(largest_difference(cpu, gpu.decode(plan)), 1e-6 * container->index().box.diagonal()) << "level " << level;
  }
}

INSTANTIATE_TEST_SUITE_P(Meshes, BatchDecoderShared, ::testing::Values("bunny.ply", "horse.ply", "igea.ply", "armadillo_86k.ply", "laurana_50k.ply"),
                         [](const auto& mesh) {
                           std::string name = mesh.param;
                           return name.substr(0, name.find_first_of("._"));
                         });

}  // namespace
}  // namespace ooc::test
