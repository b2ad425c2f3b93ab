// Whole models through the coder and the container: watertight decoding at every level, crack-free
// decoding when neighbouring tiles show different levels, identical files for any thread count, size
// against error, the rate target, corrupt containers.
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "codec/model_coder.h"
#include "ooc/error.h"
#include "ooc/mesh_stats.h"
#include "ooc/surface_distance.h"
#include "tests/fuzz/container_fixup.h"
#include "tests/partition_support.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

struct Coded {
  std::unique_ptr<partition::Partition> part;
  codec::ModelCodeSummary summary;
  std::string path;
};

Coded code(const std::string& input, const ScratchDir& dir, const std::string& name, uint32_t patch_faces, int levels,
           const std::function<void(codec::ModelCodeOptions&)>& tweak) {
  Coded c;
  c.part = partition_of(input, dir, patch_faces);
  codec::ModelCodeOptions o;
  o.remesh.levels = levels;
  o.temp_dir = dir.path();
  o.quality = 80;
  tweak(o);
  c.path = dir.file(name);
  c.summary = codec::code_model(*c.part, o, c.path);
  return c;
}

std::string file_bytes(const std::string& path) { return read_text(path); }

// On a decoded closed surface every boundary edge must be matched by another one: where neighbours
// show different levels the finer side's edges lie on the coarser side's (T-junctions), so the
// midpoint of each boundary edge lies on another boundary edge. Returns the largest miss.
double largest_gap(const TriangleMesh& m) {
  std::map<std::pair<uint32_t, uint32_t>, int> edges;
  for (const Triangle& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = t[k], b = t[(k + 1) % 3];
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
  std::vector<std::pair<uint32_t, uint32_t>> boundary;
  for (const auto& [e, n] : edges)
    if (n == 1) boundary.push_back(e);
  double worst = 0;
  for (size_t i = 0; i < boundary.size(); ++i) {
    const Vec3d p = (Vec3d(m.positions[boundary[i].first]) + Vec3d(m.positions[boundary[i].second])) * 0.5;
    double best = INFINITY;
    for (size_t j = 0; j < boundary.size(); ++j) {
      if (j == i) continue;
      const Vec3d pa(m.positions[boundary[j].first]), pb(m.positions[boundary[j].second]);
      const Vec3d d = pb - pa;
      const double t = std::clamp(dot(p - pa, d) / std::max(dot(d, d), 1e-300), 0.0, 1.0);
      best = std::min(best, length(pa + d * t - p));
    }
    worst = std::max(worst, best);
  }
  return worst;
}

TEST(ModelCoder, ClosedSurfaceDecodesWatertightAtEveryLevel) {
  ScratchDir dir;
  const Coded c = code(synthetic_sphere(dir, 40000), dir, "s.ooc", 4000, 3, [](codec::ModelCodeOptions&) {});
  ASSERT_GE(c.summary.tiles, 8u);
  const auto container = Container::open(c.path);
  EXPECT_EQ(container->index().tiles.size(), c.summary.tiles);
  EXPECT_EQ(container->index().input_triangles, 40000u);
  size_t previous = 0;
  for (int level = 0; level <= 3; ++level) {
    codec::DecodeOptions o;
    o.level = level;
    const codec::DecodedModel m = codec::decode_model(*container, o);
    const MeshStatistics st = compute_mesh_statistics(m.mesh);
    EXPECT_EQ(st.boundary_edges, 0u) << "level " << level;
    EXPECT_EQ(st.non_manifold_edges, 0u) << "level " << level;
    EXPECT_EQ(st.components, 1u) << "level " << level;
    EXPECT_EQ(st.euler_characteristic(), 2) << "level " << level;
    if (level > 0) {
      EXPECT_EQ(m.mesh.triangles.size(), 4 * previous);
    }
    previous = m.mesh.triangles.size();
    for (int l : m.tile_levels) EXPECT_EQ(l, level);
  }
}

TEST(ModelCoder, PrefixesOfEveryTileDecodeWithoutCracks) {
  ScratchDir dir;
  const Coded c = code(synthetic_sphere(dir, 40000), dir, "s.ooc", 4000, 3, [](codec::ModelCodeOptions&) {});
  const auto container = Container::open(c.path);
  const double diagonal = container->index().box.diagonal();
  uint64_t previous_bytes = 0;
  for (double fraction : {0.0, 0.1, 0.25, 0.4, 0.6, 0.8, 0.95, 1.0}) {
    codec::DecodeOptions o;
    o.byte_fraction = fraction;
    const codec::DecodedModel m = codec::decode_model(*container, o);
    EXPECT_GE(m.bytes_read, previous_bytes);
    previous_bytes = m.bytes_read;
    EXPECT_LE(largest_gap(m.mesh), 1e-6 * diagonal) << "fraction " << fraction;
    EXPECT_EQ(compute_mesh_statistics(m.mesh).non_manifold_edges, 0u);
  }
  // Every tile at its own level, or cut inside a level, as a viewer picks them.
  for (uint32_t seed = 0; seed < 4; ++seed) {
    codec::DecodeOptions o;
    o.tile_bytes = [&](uint32_t t, const TileEntry& e) -> uint64_t {
      const uint32_t k = (t * 7 + seed * 3) % 5;
      return k < e.level_end.size() ? e.level_end[k] - (seed % 2) * (e.level_end[k] - e.level_end[k > 0 ? k - 1 : 0]) / 3 : e.bytes();
    };
    const codec::DecodedModel m = codec::decode_model(*container, o);
    EXPECT_GT(std::set<int>(m.tile_levels.begin(), m.tile_levels.end()).size(), 2u);
    EXPECT_LE(largest_gap(m.mesh), 1e-6 * diagonal) << "seed " << seed;
    EXPECT_EQ(compute_mesh_statistics(m.mesh).non_manifold_edges, 0u);
  }
}

TEST(ModelCoder, FilesAreIdenticalForAnyThreadCount) {
  ScratchDir dir;
  const std::string input = synthetic_sphere(dir, 30000);
  std::string one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = file_bytes(code(input, dir, "one.ooc", 3000, 3, [](codec::ModelCodeOptions&) {}).path);
  }
  two = file_bytes(code(input, dir, "two.ooc", 3000, 3, [](codec::ModelCodeOptions&) {}).path);
  EXPECT_GT(one.size(), 1000u);
  EXPECT_TRUE(one == two);
  // Golden: the whole container (remesher, coder, index). Update only with a format change or an
  // intended change of the encoder's output (last: container 11.0, the base's ranked candidates, "more"
  // contexts, recent escapes and positions in the order of best support, 2026-12-25; before: container
  // 10.0, the same level's earlier neighbours as the details' contexts, 2026-12-25; before: normal offsets placed where the line crosses the
  // foot's triangle, 2026-12-25; before: container 9.0, dual-rate probabilities and adaptive
  // magnitude escapes, 2026-12-25; before: the allocation's own weights, coarse levels weighing less,
  // 2026-12-25; before: the BVH in Morton order, whose ties between equally
  // near triangles can name another one on this symmetric sphere, 2026-12-24; before: seeds in the base's thin parts, three fidelity
  // rounds and collapsed triangles kept relaxed, 2026-12-24; before: the surface walk's prepared triangles, fins in the
  // fidelity rounds, 2026-12-24; before: the surface fit of the two finest levels, 2026-12-24;
  // before: the closed-loop refit of the details, 2026-12-24; before: the snapped vertices' neighbours relaxed around them, 2026-12-24; before: container 8.0, the update weight 0.375, 2026-12-24;
  // before: normal offsets, 2026-12-24; before: container 7.0,
  // signs coded with contexts, 2026-12-23; before: seams sampled by their smoothed length, bridges
  // caught by the fidelity rounds, level errors that never rise with the level, 2026-12-23; before:
  // container 6.0, the base's positions after its
  // connectivity, the steps as exponents and the model's curve adjustments, 2026-12-22; before: container 5.0, tile entries in blocks
  // and 512-byte pages, 2026-12-21; feature snapping, 2026-12-18; buckets of at most eight patches, so
  // this sphere is cut in two; container 3.0, the butterfly's wings).
  const auto* data = reinterpret_cast<const uint8_t*>(one.data());
  EXPECT_EQ(checksum64(std::span<const uint8_t>(data, one.size())), 9690524816874842832ull) << one.size();
}

TEST(ModelCoder, FinerQualityCostsBytesAndBuysAccuracy) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const TriangleMesh input = load_mesh(path);
  uint64_t previous_size = 0;
  double previous_psnr = 1e9;
  for (int q : {56, 80, 104}) {
    const Coded c = code(path, dir, "b.ooc", 20000, 4, [&](codec::ModelCodeOptions& o) { o.quality = q; });
    const auto container = Container::open(c.path);
    const codec::DecodedModel m = codec::decode_model(*container, {});
    const double psnr = compare_meshes(input, m.mesh).psnr_rms;
    if (previous_size) {
      EXPECT_LT(c.summary.file_bytes, previous_size) << "q " << q;
      EXPECT_LT(psnr, previous_psnr) << "q " << q;
    }
    if (q == 56) {
      EXPECT_GE(psnr, 68.0);
    }
    if (q == 104) {
      EXPECT_GE(psnr, 50.0);
    }
    previous_size = c.summary.file_bytes;
    previous_psnr = psnr;
    std::remove(c.path.c_str());
  }
}

// --rate takes the finest quality whose whole file fits the budget: the file fits, the codings that
// chose it counted its bytes exactly, and one quality step finer (about 9% more rate) would not fit.
TEST(ModelCoder, RateTargetTakesTheFinestQualityThatFits) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  for (double bpv : {2.0, 6.0}) {
    const Coded c = code(path, dir, "b.ooc", 20000, 4, [&](codec::ModelCodeOptions& o) {
      o.quality = -1;
      o.bits_per_vertex = bpv;
    });
    const double budget = bpv * double(c.part->stats().input_vertices) / 8.0;
    EXPECT_LE(double(c.summary.file_bytes), budget) << bpv;
    EXPECT_GE(double(c.summary.file_bytes), 0.85 * budget) << bpv;
    EXPECT_GE(c.summary.rate_codings, 2) << "the search also tries a step finer";
    EXPECT_EQ(c.summary.estimated_bits, 8.0 * double(c.summary.file_bytes)) << "counted exactly";
    ASSERT_GT(c.summary.quality, 0);
    const Coded finer = code(path, dir, "f.ooc", 20000, 4, [&](codec::ModelCodeOptions& o) { o.quality = c.summary.quality - 1; });
    EXPECT_GT(double(finer.summary.file_bytes), budget) << bpv << ": quality " << c.summary.quality - 1 << " fits too";
    std::remove(c.path.c_str());
    std::remove(finer.path.c_str());
  }
}

// --psnr: the quality chosen from the trial codings' measured distortion lands the decoded surface on
// its target against the semi-regular one (measured on the public meshes at 60-80 dB: -0.3 to +1.0 dB,
// the quality grid's eighth-octave steps moving the PSNR by about 0.75 dB each; before the measurement
// the open-loop estimate landed 3-5 dB above).
TEST(ModelCoder, PsnrTargetLandsOnItsTarget) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const auto part = partition_of(path, dir, 20000);
  codec::ModelRemeshOptions remesh;
  remesh.levels = 4;
  const TriangleMesh semi_regular = codec::weld_level(codec::remesh_model(*part, remesh), 4);
  for (const double target : {62.0, 70.0}) {
    const Coded c = code(path, dir, "b.ooc", 20000, 4, [&](codec::ModelCodeOptions& o) {
      o.quality = -1;
      o.psnr = target;
    });
    const auto container = Container::open(c.path);
    const double psnr = compare_meshes(semi_regular, codec::decode_model(*container, {}).mesh).psnr_rms;
    EXPECT_GE(psnr, target - 0.5) << "estimated " << c.summary.estimated_psnr;
    EXPECT_LE(psnr, target + 1.2) << "estimated " << c.summary.estimated_psnr;
    EXPECT_NEAR(c.summary.estimated_psnr, target, 0.8);
    std::remove(c.path.c_str());
  }
}

// The lattice quantizer (an option) at equal rate against the scalar one, on a real scan: the rate
// target holds, the decoded surface is manifold, and it is about as accurate (measured: 0 to
// +0.4 dB on the public meshes, BENCHMARKS.md, "The quantizer"; -0.10 dB here since seams are sampled
// by their smoothed length, 2026-12-23).
TEST(ModelCoder, LatticeQuantizerMeetsTheRateAndIsAboutAsAccurate) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const TriangleMesh input = load_mesh(path);
  const double bpv = 3.0;
  double psnr[2] = {0, 0};
  for (int lattice = 0; lattice < 2; ++lattice) {
    const Coded c = code(path, dir, "b.ooc", 20000, 4, [&](codec::ModelCodeOptions& o) {
      o.quality = -1;
      o.bits_per_vertex = bpv;
      o.quantizer = lattice ? codec::Quantizer::lattice : codec::Quantizer::scalar;
    });
    const auto container = Container::open(c.path);
    EXPECT_EQ(codec::container_params(*container).quantizer, lattice ? codec::Quantizer::lattice : codec::Quantizer::scalar);
    EXPECT_EQ(container->index().flags, lattice ? kFlagCodecExtension : 0u);
    if (lattice) {
      // The lattice parameters without the header's flag (what a 2.0 writer could not have made): refused.
      std::string bytes = read_text(c.path);
      const uint32_t no_flags = 0;
      std::memcpy(bytes.data() + 12, &no_flags, 4);
      const uint64_t sum = checksum64(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(bytes.data()), 160));
      std::memcpy(bytes.data() + 160, &sum, 8);
      write_bytes(dir.file("unflagged.ooc"), bytes);
      const auto unflagged = Container::open(dir.file("unflagged.ooc"));
      try {
        codec::container_params(*unflagged);
        ADD_FAILURE() << "lattice parameters accepted without the header flag";
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("lacks its flag"), std::string::npos) << e.what();
      }
    }
    const double actual = 8.0 * double(c.summary.file_bytes) / double(c.part->stats().input_vertices);
    EXPECT_NEAR(actual, bpv, 0.1 * bpv) << "lattice " << lattice;
    const codec::DecodedModel m = codec::decode_model(*container, {});
    EXPECT_EQ(compute_mesh_statistics(m.mesh).non_manifold_edges, 0u) << "lattice " << lattice;
    psnr[lattice] = compare_meshes(input, m.mesh).psnr_rms;
    std::remove(c.path.c_str());
  }
  EXPECT_GE(psnr[1], psnr[0] - 0.25) << "scalar " << psnr[0] << " dB, lattice " << psnr[1] << " dB";
  EXPECT_LE(psnr[1], psnr[0] + 1.0) << "scalar " << psnr[0] << " dB, lattice " << psnr[1] << " dB";
}

TEST(ModelCoder, CorruptOrTruncatedContainersAreClearErrors) {
  ScratchDir dir;
  const Coded c = code(synthetic_sphere(dir, 20000), dir, "s.ooc", 4000, 2, [](codec::ModelCodeOptions&) {});
  const std::string good = file_bytes(c.path);
  const auto container = Container::open(c.path);
  const TileEntry tile = container->index().tiles[1];
  auto expect_error = [&](const std::string& bytes, const std::string& message) {
    write_bytes(dir.file("bad.ooc"), bytes);
    try {
      const auto bad = Container::open(dir.file("bad.ooc"));
      codec::decode_model(*bad, {});
      ADD_FAILURE() << "no error; expected: " << message;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.ooc"), std::string::npos) << e.what();
    }
  };
  std::string flipped = good;
  flipped[tile.level_offset[1] + (tile.level_end[1] - tile.level_end[0]) - 1] ^= 0x10;  // the last byte of its level 1
  expect_error(flipped, "): checksum mismatch");
  expect_error(good.substr(0, good.size() - 10), "truncated");
  expect_error(good.substr(0, 40), "truncated inside the header");
  expect_error(good.substr(0, 6), "shorter than the header");
  std::string index = good;
  index[container->index().blocks[0].offset - 5] ^= 1;  // the index's last page checksum
  expect_error(index, "index checksum mismatch");
  std::string block = good;
  block[good.size() - 5] ^= 1;  // the last tile block
  expect_error(block, ": tile block 0 (tiles 0..");
  std::string header = good;
  header[40] ^= 1;
  expect_error(header, "header checksum mismatch");
  expect_error("PLY\n" + good.substr(4), "bad magic");
}

// The container fuzzer's corpus: the seeds are valid containers of this format version (so the fuzzer
// starts from files that decode), and every input, checksums fixed up as the fuzzer does, decodes or
// fails with an ooc::Error.
TEST(ModelCoder, ContainerFuzzCorpusOpensOrFailsClearly) {
  ScratchDir dir;
  size_t seeds = 0, files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::string(OOC_SOURCE_DIR) + "/tests/fuzz/corpus/container")) {
    const std::string text = read_text(entry.path().string());
    std::vector<uint8_t> bytes(text.begin(), text.end());
    const bool seed = entry.path().extension() == ".ooc";
    if (!seed) fuzz::fix_container_checksums(bytes);
    write_bytes(dir.file("c.ooc"), std::string(bytes.begin(), bytes.end()));
    try {
      const auto container = Container::open(dir.file("c.ooc"));
      const codec::DecodedModel m = codec::decode_model(*container, {});
      if (seed) {
        EXPECT_GT(m.mesh.triangles.size(), 100u) << entry.path();
        ++seeds;
      }
    } catch (const Error& e) {
      EXPECT_FALSE(seed) << entry.path() << ": " << e.what();
    }
    ++files;
  }
  EXPECT_GE(seeds, 3u);
  EXPECT_GE(files, seeds);
}

TEST(ModelCoder, OptionsAreValidated) {
  ScratchDir dir;
  const std::string input = synthetic_sphere(dir, 2000);
  EXPECT_THROW(code(input, dir, "x.ooc", 4000, 2, [](codec::ModelCodeOptions& o) { o.psnr = 60; }), Error);  // two targets
  EXPECT_THROW(code(input, dir, "x.ooc", 4000, 2, [](codec::ModelCodeOptions& o) { o.remesh.adaptive = 0.1; }), Error);
  EXPECT_FALSE(file_exists(dir.file("x.ooc")));
}

}  // namespace
}  // namespace ooc::test
