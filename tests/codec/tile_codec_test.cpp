// Tile coding: the base coder, the subdivision in the decoder's numbering, the coefficient coder, and
// whole tiles: round trips, prefixes at every level, cut streams, seams that decode bit-identically on
// both sides, corrupt input.
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>
#include <set>

#include "codec/base_coder.h"
#include "codec/coefficient_coder.h"
#include "codec/quantizer.h"
#include "codec/model_remesh.h"
#include "codec/subdivision.h"
#include "codec/range_coder.h"
#include "codec/tile_codec.h"
#include "ooc/container.h"
#include "tests/partition_support.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

struct Remeshed {
  std::unique_ptr<partition::Partition> part;
  codec::ModelRemesh model;
};

Remeshed remesh(const std::string& path, const ScratchDir& dir, uint32_t patch_faces, int levels) {
  Remeshed r;
  r.part = partition_of(path, dir, patch_faces);
  codec::ModelRemeshOptions mo;
  mo.levels = levels;
  r.model = codec::remesh_model(*r.part, mo);
  return r;
}

// Curve slots for the tests: the seam id, or a slot past every seam for the input boundary.
std::vector<int32_t> slots_of(const codec::PatchRemesh& p) {
  std::vector<int32_t> s;
  for (uint32_t seam : p.seam_of_curve) s.push_back(seam == UINT32_MAX ? 1 << 20 : static_cast<int32_t>(seam));
  return s;
}

codec::CodingParams params_for(const Remeshed& r, int levels, double lambda) {
  Box3 box;
  double area = 0;
  uint64_t base = 0;
  for (const auto& p : r.model.patches) {
    for (const Vec3f& q : p.result.mesh.positions) box.add(q);
    base += p.result.mesh.level_end[0];
  }
  for (const auto& info : r.part->patches()) area += info.area;
  std::vector<double> vertex_area;
  for (int k = 0; k <= levels; ++k) vertex_area.push_back(area / (double(base) * std::pow(4.0, k)));
  return codec::coding_params(box, levels, lambda * std::pow(box.diagonal(), 4), vertex_area);
}

// Whether v is on an edge without exactly two triangles (the base coder keeps those on the lattice).
bool on_boundary_of(const std::vector<Triangle>& triangles, uint32_t v) {
  std::map<uint64_t, int> count;
  for (const Triangle& t : triangles)
    for (int k = 0; k < 3; ++k)
      if (t[k] == v || t[(k + 1) % 3] == v) ++count[codec::edge_key(t[k], t[(k + 1) % 3])];
  for (const auto& [key, n] : count)
    if (n != 2) return true;
  return false;
}

TEST(BaseCoder, RoundTripsRemeshedBasesAndMessyTriangleSets) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const Remeshed r = remesh(path, dir, 12000, 1);
  std::vector<codec::BaseTopology> inputs;
  std::vector<std::vector<codec::LatticeCoordinates>> positions;
  for (const auto& p : r.model.patches) {
    const auto& m = p.result.mesh;
    codec::BaseTopology b;
    b.vertices = m.level_end[0];
    b.triangles = m.base;
    b.corner.assign(m.corner.begin(), m.corner.begin() + b.vertices);
    for (uint64_t k : codec::boundary_edges(m.base)) b.curve_edges.push_back({k, static_cast<int32_t>(k % 5)});
    inputs.push_back(b);
    // The remeshed positions on a lattice of 2^-14 of the box.
    std::vector<codec::LatticeCoordinates> x(b.vertices);
    for (uint32_t v = 0; v < b.vertices; ++v)
      for (int c = 0; c < 3; ++c) x[v][c] = double(m.positions[v][c]) * 16384.0 / 0.3;
    positions.push_back(x);
  }
  // Two components, a non-manifold edge (three triangles), a flipped triangle, a vertex shared by two
  // otherwise separate fans.
  codec::BaseTopology messy;
  messy.vertices = 10;
  messy.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}, {2, 1, 3}, {5, 6, 7}, {6, 8, 7}, {7, 8, 9}, {4, 1, 9}};
  messy.corner.assign(10, 0);
  messy.corner[4] = 1;
  for (uint64_t k : codec::boundary_edges(messy.triangles)) messy.curve_edges.push_back({k, 3});
  inputs.push_back(messy);
  std::mt19937 rng(5);
  {
    std::vector<codec::LatticeCoordinates> x(messy.vertices);
    for (auto& p : x)
      for (auto& c : p) c = double(static_cast<int64_t>(rng() % 2000000) - 1000000) + 0.001 * (rng() % 1000);
    positions.push_back(x);
  }
  for (const int tangent_steps : {1, 3}) {
    for (size_t i = 0; i < inputs.size(); ++i) {
      const codec::BaseTopology& in = inputs[i];
      std::vector<uint8_t> bytes;
      std::vector<uint32_t> old_of_new;
      const codec::CodedBase coded = codec::encode_base(in, positions[i], tangent_steps, bytes, old_of_new);
      // The same triangles, orientations and corners, renumbered.
      ASSERT_EQ(old_of_new.size(), in.vertices);
      std::multiset<std::array<uint32_t, 3>> want, got;
      auto canon = [](Triangle t) {
        while (t[0] > t[1] || t[0] > t[2]) t = {t[1], t[2], t[0]};
        return t;
      };
      for (const Triangle& t : in.triangles) want.insert(canon(t));
      for (const Triangle& t : coded.topology.triangles) got.insert(canon({old_of_new[t[0]], old_of_new[t[1]], old_of_new[t[2]]}));
      EXPECT_EQ(want, got);
      // Boundary vertices on the lattice exactly, interior ones within the frame's half steps (one
      // lattice step along the normal, tangent_steps along the tangents).
      const double bound = 0.5 * std::sqrt(1.0 + 2.0 * tangent_steps * tangent_steps) + 1e-9;
      uint32_t interior = 0;
      for (uint32_t v = 0; v < in.vertices; ++v) {
        const auto& x = positions[i][old_of_new[v]];
        const auto& y = coded.position[v];
        if (on_boundary_of(coded.topology.triangles, v)) {
          for (int c = 0; c < 3; ++c) {
            EXPECT_EQ(y[c], double(std::llround(x[c]))) << "boundary vertex " << v;
          }
        } else {
          ++interior;
          const double e = std::sqrt((x[0] - y[0]) * (x[0] - y[0]) + (x[1] - y[1]) * (x[1] - y[1]) + (x[2] - y[2]) * (x[2] - y[2]));
          EXPECT_LE(e, bound) << "interior vertex " << v;
        }
        EXPECT_EQ(coded.topology.corner[v], in.corner[old_of_new[v]]);
      }
      if (i + 1 < inputs.size()) {
        EXPECT_GT(interior, in.vertices / 2) << "a remeshed base is mostly interior";
      }
      codec::CodedBase decoded;
      std::string why;
      ASSERT_TRUE(codec::decode_base(bytes, in.vertices, static_cast<uint32_t>(in.triangles.size()), decoded, &why)) << why;
      EXPECT_EQ(decoded.topology.triangles, coded.topology.triangles);
      EXPECT_EQ(decoded.topology.curve_edges, coded.topology.curve_edges);
      EXPECT_EQ(decoded.position, coded.position) << "the decoder reconstructs the encoder's positions bit for bit";
      // The edge count the decoder reports gives the level sizes that sorting the edges gives.
      EXPECT_EQ(codec::level_sizes(decoded.topology.vertices, decoded.edges, decoded.topology.triangles.size(), 4),
                codec::level_sizes(decoded.topology.vertices, decoded.topology.triangles, 4));
      // Cut or wrong counts: a clean failure or some mesh, never a crash or a hang.
      for (size_t keep = 0; keep < bytes.size(); keep += 1 + bytes.size() / 50) {
        codec::CodedBase cut;
        codec::decode_base(std::span<const uint8_t>(bytes).first(keep), in.vertices, static_cast<uint32_t>(in.triangles.size()), cut, &why);
      }
      EXPECT_FALSE(codec::decode_base(bytes, in.vertices + 1, static_cast<uint32_t>(in.triangles.size()), decoded, &why));
    }
  }
  // Connectivity is cheap: under 3 bits per base vertex besides the positions (all zero here). This
  // base took 3.5 bits before the candidates were ranked, the "more" bits took the boundary found so
  // far as context and escapes were coded by how recent they are (container 11.0: 2.5).
  std::vector<uint8_t> bytes;
  std::vector<uint32_t> order;
  const auto& b = inputs.front();
  codec::encode_base(b, std::vector<codec::LatticeCoordinates>(b.vertices, codec::LatticeCoordinates{}), 1, bytes, order);
  EXPECT_LT(bytes.size() * 8.0 / b.vertices, 3.0) << "bits per base vertex for the connectivity";
  // Interior positions in the frame cost fewer bits with a coarser tangential step.
  std::vector<uint8_t> fine, coarse;
  codec::encode_base(b, positions.front(), 1, fine, order);
  codec::encode_base(b, positions.front(), 4, coarse, order);
  EXPECT_LT(coarse.size(), fine.size());
}

// Codes b with its positions (tangential step 2) and decodes it again; the decoded base must have the
// encoder's triangles and positions bit for bit.
codec::CodedBase round_trip(const codec::BaseTopology& b, const std::vector<codec::LatticeCoordinates>& position, const std::string& what) {
  std::vector<uint8_t> bytes;
  std::vector<uint32_t> old_of_new;
  const codec::CodedBase coded = codec::encode_base(b, position, 2, bytes, old_of_new);
  codec::CodedBase decoded;
  std::string why;
  EXPECT_TRUE(codec::decode_base(bytes, b.vertices, static_cast<uint32_t>(b.triangles.size()), decoded, &why)) << what << ": " << why;
  EXPECT_EQ(decoded.topology.triangles, coded.topology.triangles) << what;
  EXPECT_EQ(decoded.position, coded.position) << what;
  EXPECT_EQ(decoded.topology.curve_edges, coded.topology.curve_edges) << what;
  return decoded;
}

// A vertex with tens of thousands of triangles around it (a fan: a CAD model's cap, or a hostile file)
// round-trips, and so do many fans around one vertex (sectors): the neighbour lists switch to an index
// past a few dozen entries, which this is the case that reaches (before the index, a fan of 40k
// triangles took 3 s to encode and 3 s to decode, quadratically).
TEST(BaseCoder, RoundTripsAVertexOfManyTriangles) {
  for (const bool sectors : {false, true}) {
    codec::BaseTopology b;
    const uint32_t n = 60000;
    b.vertices = n + 1;
    for (uint32_t i = 0; i < n; ++i) {
      if (sectors && i % 100 == 99) continue;  // a gap every 100 triangles: 600 separate sectors
      b.triangles.push_back({0, 1 + i, 1 + (i + 1) % n});
    }
    b.corner.assign(b.vertices, 0);
    for (uint64_t key : codec::boundary_edges(b.triangles)) b.curve_edges.push_back({key, 0});
    std::vector<codec::LatticeCoordinates> position(b.vertices);
    for (uint32_t v = 0; v < b.vertices; ++v) position[v] = {double(v % 1000), double(v / 1000), double(v % 7)};
    const codec::CodedBase decoded = round_trip(b, position, sectors ? "sectors" : "fan");
    // n spokes and n rim edges; a gap removes one rim edge (each spoke keeps a triangle).
    EXPECT_EQ(decoded.edges, uint64_t{2 * n} - (sectors ? 600 : 0));
  }
}

// A "book": 100,000 triangles on one edge (a hostile file's connectivity). Every page's vertex is a
// front neighbour of both spine vertices, so each page looked through all of them before the
// candidates were capped (quadratic: minutes); now it round-trips at once.
TEST(BaseCoder, RoundTripsABookOfManyTriangles) {
  codec::BaseTopology b;
  const uint32_t pages = 100000;
  b.vertices = pages + 2;
  for (uint32_t i = 0; i < pages; ++i) b.triangles.push_back({0, 1, 2 + i});
  b.corner.assign(b.vertices, 0);
  for (uint64_t key : codec::boundary_edges(b.triangles)) b.curve_edges.push_back({key, 0});
  std::vector<codec::LatticeCoordinates> position(b.vertices);
  for (uint32_t v = 0; v < b.vertices; ++v) position[v] = {double(v % 100), double(v / 100), double(v % 3)};
  EXPECT_EQ(round_trip(b, position, "book").edges, uint64_t{1} + 2 * pages);
}

TEST(Subdivision, ReproducesTheRemeshersNumbering) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const Remeshed r = remesh(path, dir, 12000, 3);
  for (const auto& p : r.model.patches) {
    const auto& m = p.result.mesh;
    codec::BaseTopology b;
    b.vertices = m.level_end[0];
    b.triangles = m.base;
    b.corner.assign(m.corner.begin(), m.corner.begin() + b.vertices);
    for (uint64_t k : codec::boundary_edges(m.base)) b.curve_edges.push_back({k, 0});
    const codec::SemiRegularMesh s = codec::subdivide(b, 3);
    EXPECT_EQ(s.level_end, m.level_end);
    EXPECT_EQ(s.parents, m.parents);
    EXPECT_EQ(s.faces, m.faces);
    for (size_t v = 0; v < s.curve.size(); ++v) EXPECT_EQ(s.curve[v] >= 0, m.curve[v] >= 0) << v;
  }
}

// Each vertex a level adds has 4 neighbours among the level's new vertices (the middle triangles of
// the two split triangles it lies in) on a closed surface; earlier_neighbours() gives those that come
// before it in its chunk, as chunk indices. Seven levels of an octahedron: level 7 adds 49152 vertices,
// three chunks.
TEST(Subdivision, EarlierNeighboursAreTheLevelsNeighboursBeforeInTheChunk) {
  codec::BaseTopology b;
  b.vertices = 6;
  b.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  b.corner.assign(6, 0);
  const int levels = 7;
  const codec::SemiRegularMesh mesh = codec::subdivide(b, levels);
  ASSERT_GT(mesh.level_end[7] - mesh.level_end[6], 2 * codec::kChunkVertices);
  for (int k = 1; k <= levels; ++k) {
    const uint32_t lo = mesh.level_end[static_cast<size_t>(k - 1)], hi = mesh.level_end[static_cast<size_t>(k)];
    std::vector<std::set<uint32_t>> all(hi - lo);
    for (const Triangle& t : mesh.faces[static_cast<size_t>(k)])
      if (t[0] >= lo && t[1] >= lo && t[2] >= lo)
        for (uint32_t x : t)
          for (uint32_t y : t)
            if (x != y) all[x - lo].insert(y);
    const std::vector<codec::EarlierNeighbours> earlier = codec::earlier_neighbours(mesh, k);
    ASSERT_EQ(earlier.size(), hi - lo);
    size_t listed = 0;
    for (uint32_t v = lo; v < hi; ++v) {
      ASSERT_EQ(all[v - lo].size(), 4u) << k << " " << v;
      const uint32_t chunk_begin = lo + (v - lo) / codec::kChunkVertices * codec::kChunkVertices;
      std::vector<uint16_t> expected;
      for (uint32_t u : all[v - lo])
        if (u < v && u >= chunk_begin) expected.push_back(static_cast<uint16_t>(u - chunk_begin));
      std::vector<uint16_t> got;
      for (uint16_t j : earlier[v - lo])
        if (j != codec::kNoNeighbour) got.push_back(j);
      EXPECT_EQ(got, expected) << k << " " << v;
      listed += got.size();
    }
    // Every neighbour pair is listed once (at its later vertex), but for the pairs a chunk border cuts.
    if (hi - lo <= codec::kChunkVertices) EXPECT_EQ(listed, 2 * size_t{hi - lo}) << k;
    else EXPECT_LT(listed, 2 * size_t{hi - lo}) << k;
    // The same from the triangles in another order (the walk that does not rely on subdivide()'s layout).
    codec::SemiRegularMesh shuffled = mesh;
    std::shuffle(shuffled.faces[static_cast<size_t>(k)].begin(), shuffled.faces[static_cast<size_t>(k)].end(), std::mt19937(static_cast<unsigned>(k)));
    EXPECT_EQ(codec::earlier_neighbours(shuffled, k), earlier) << k;
  }
}

// Codes `q` as one chunk and decodes it whole, then from its first 1/10, 1/2 and all but its last byte:
// whole, every coded component comes back and the others are 0; from a prefix, the vertices reported
// exact come back so, the rest are 0, and a longer prefix is never worse. `exact`: the count per prefix.
void check_chunk_round_trip(const std::vector<codec::QuantizedDetail>& q, const std::vector<codec::CoefficientContext>& ctx,
                            codec::ComponentMask mask, std::array<size_t, 3>& exact) {
  std::vector<uint8_t> bytes;
  codec::encode_chunk(q, ctx, mask, bytes);
  auto expect_prefix = [&](const std::vector<codec::QuantizedDetail>& out, size_t n) {
    for (size_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c)
        ASSERT_EQ(out[i][static_cast<size_t>(c)], mask.coded(ctx[i].curve, c) ? q[i][static_cast<size_t>(c)] : 0) << i;
    for (size_t i = n; i < q.size(); ++i) ASSERT_EQ(out[i], (codec::QuantizedDetail{0, 0, 0})) << i;
  };
  std::vector<codec::QuantizedDetail> out(q.size());
  ASSERT_EQ(codec::decode_chunk(bytes, true, ctx, mask, out), q.size());
  ASSERT_NO_FATAL_FAILURE(expect_prefix(out, q.size()));
  const size_t keeps[3] = {bytes.size() / 10, bytes.size() / 2, bytes.size() - 1};
  for (size_t k = 0; k < 3; ++k) {
    exact[k] = codec::decode_chunk(std::span<const uint8_t>(bytes).first(keeps[k]), false, ctx, mask, out);
    if (k > 0) {
      EXPECT_GE(exact[k], exact[k - 1]);
    }
    ASSERT_NO_FATAL_FAILURE(expect_prefix(out, exact[k]));
  }
}

TEST(CoefficientCoder, RoundTripsChunksAndDecodesPrefixes) {
  std::mt19937 rng(9);
  std::geometric_distribution<int> mag(0.3);
  std::vector<codec::QuantizedDetail> q(5000);
  std::vector<codec::CoefficientContext> ctx(q.size());
  for (size_t i = 0; i < q.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      int v = rng() % 3 == 0 ? mag(rng) : 0;
      if (i % 997 == 0) v = 1000000 + static_cast<int>(i);  // escapes
      q[i][static_cast<size_t>(c)] = rng() % 2 ? v : -v;
    }
    ctx[i].curve = i % 7 == 0;
    ctx[i].parent_class = static_cast<uint8_t>(i % 3);
    for (size_t c = 0; c < 3; ++c) ctx[i].parent_sign[c] = static_cast<int8_t>(static_cast<int>((i + c) % 5) - 2);  // every sign context
  }
  for (const codec::ComponentMask mask : {codec::ComponentMask{}, codec::ComponentMask{1, 7}}) {
    std::array<size_t, 3> exact{};
    ASSERT_NO_FATAL_FAILURE(check_chunk_round_trip(q, ctx, mask, exact));
    EXPECT_GT(exact[2], q.size() / 2);
  }
}

// The same level's earlier neighbours are contexts: details that cluster on a grid (blobs of one sign,
// the rest zero; each vertex's earlier neighbours the two above it, not the previous vertex, whose
// magnitude is a context already) code shorter with them than without, and a decoder given other
// neighbours does not reproduce them.
TEST(CoefficientCoder, SameLevelNeighboursShortenClusteredDetails) {
  constexpr int kWidth = 128;
  std::vector<codec::QuantizedDetail> q(kWidth * 120);
  const std::vector<codec::CoefficientContext> ctx(q.size());
  std::vector<codec::EarlierNeighbours> earlier(q.size(), codec::kNoNeighbours);
  std::mt19937 rng(3);
  for (size_t i = 0; i < q.size(); ++i) {
    const double x = static_cast<double>(i % kWidth), y = static_cast<double>(i / kWidth);
    const double field = std::sin(x / 9.0) * std::sin(y / 7.0);
    const int magnitude = std::fabs(field) > 0.6 ? 1 + static_cast<int>(rng() % 3) : (rng() % 50 == 0 ? 1 : 0);
    q[i] = {field < 0 ? -magnitude : magnitude, 0, 0};
    if (i >= kWidth) earlier[i] = {static_cast<uint16_t>(i - kWidth), static_cast<uint16_t>(i - kWidth + 1), codec::kNoNeighbour, codec::kNoNeighbour};
  }
  const codec::ComponentMask mask{1, 1};
  std::vector<uint8_t> coded_with, coded_without;
  codec::encode_chunk(q, ctx, mask, coded_with, earlier);
  codec::encode_chunk(q, ctx, mask, coded_without);
  EXPECT_LT(static_cast<double>(coded_with.size()), 0.85 * static_cast<double>(coded_without.size())) << coded_with.size() << " " << coded_without.size();
  std::vector<codec::QuantizedDetail> out(q.size());
  ASSERT_EQ(codec::decode_chunk(coded_with, true, ctx, mask, out, earlier), q.size());
  EXPECT_EQ(out, q);
  ASSERT_EQ(codec::decode_chunk(coded_without, true, ctx, mask, out), q.size());
  EXPECT_EQ(out, q);
  codec::decode_chunk(coded_with, true, ctx, mask, out);
  EXPECT_NE(out, q);
  // Neighbours at or after the vertex (which a decoder has not decoded yet) are not read.
  std::vector<codec::EarlierNeighbours> later = earlier;
  for (size_t i = kWidth; i + 1 < q.size(); ++i) later[i][2] = static_cast<uint16_t>(i + 1);
  std::vector<uint8_t> coded_later;
  codec::encode_chunk(q, ctx, mask, coded_later, later);
  EXPECT_EQ(coded_later, coded_with);
  // A table that is not one per vertex is refused.
  EXPECT_THROW(codec::encode_chunk(q, ctx, mask, coded_later, std::span<const codec::EarlierNeighbours>(earlier).first(10)), std::invalid_argument);
}

// Every chunk is coded with the estimate that codes it shorter (range_coder.h), which its first bit
// names: a stationary chunk (independent coefficients) with the slow estimate alone, one whose density
// drifts (blocks of 400 vertices alternating between 5% and 60% nonzero) with the mixed one.
TEST(CoefficientCoder, ChunksTakeTheShorterEstimate) {
  for (const bool drifting : {false, true}) {
    std::mt19937 rng(5);
    std::geometric_distribution<int> mag(0.4);
    std::vector<codec::QuantizedDetail> q(16000);
    const std::vector<codec::CoefficientContext> ctx(q.size());
    for (size_t i = 0; i < q.size(); ++i) {
      const double density = drifting ? ((i / 400) % 2 ? 0.6 : 0.05) : 0.3;
      const int v = std::bernoulli_distribution(density)(rng) ? 1 + mag(rng) : 0;
      q[i] = {rng() % 2 ? v : -v, 0, 0};
    }
    const codec::ComponentMask mask{1, 1};
    std::vector<uint8_t> bytes;
    codec::encode_chunk(q, ctx, mask, bytes);
    EXPECT_EQ(codec::RangeDecoder(bytes).estimate(), drifting ? codec::Estimate::mixed : codec::Estimate::slow) << drifting;
    std::vector<codec::QuantizedDetail> out(q.size());
    ASSERT_EQ(codec::decode_chunk(bytes, true, ctx, mask, out), q.size());
    EXPECT_EQ(out, q);
  }
}

// The BCC lattice quantizer: the nearest lattice point (against every candidate of both cosets around
// the point), a valid doubled point, the error within the lattice's covering radius, odd symmetry
// away from zero components.
TEST(LatticeQuantizer, GivesTheNearestBccPoint) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> value(-20.0, 20.0), log_step(-6.0, 2.0);
  for (int trial = 0; trial < 20000; ++trial) {
    double x[3], step[3];
    for (int c = 0; c < 3; ++c) {
      x[c] = value(rng) * (trial % 3 == 0 ? 0.05 : 1.0);
      step[c] = std::exp2(log_step(rng));
    }
    const auto q = codec::lattice_quantize(x, step);
    ASSERT_TRUE(((q[0] ^ q[1]) & 1) == 0 && ((q[1] ^ q[2]) & 1) == 0) << trial;  // one coset
    double y[3], chosen = 0;
    for (int c = 0; c < 3; ++c) {
      y[c] = x[c] / (step[c] * codec::kLatticeScale);
      const double r = codec::lattice_dequantize(q[static_cast<size_t>(c)], step[c]) - x[c];
      chosen += (r / (step[c] * codec::kLatticeScale)) * (r / (step[c] * codec::kLatticeScale));
    }
    double best = INFINITY;
    for (int coset = 0; coset < 2; ++coset)
      for (int corner = 0; corner < 8; ++corner) {
        double d = 0;
        for (int c = 0; c < 3; ++c) {
          const double offset = coset ? 0.5 : 0.0;
          const double p = std::floor(y[c] - offset) + offset + ((corner >> c) & 1);
          d += (y[c] - p) * (y[c] - p);
        }
        best = std::min(best, d);
      }
    ASSERT_NEAR(chosen, best, 1e-9) << trial;
    ASSERT_LE(chosen, 5.0 / 16.0 + 1e-9) << trial;  // the BCC covering radius, sqrt(5) / 4
    double minus[3] = {-x[0], -x[1], -x[2]};
    const auto m = codec::lattice_quantize(minus, step);
    for (int c = 0; c < 3; ++c) ASSERT_EQ(m[static_cast<size_t>(c)], -q[static_cast<size_t>(c)]) << trial;
  }
}

// Lattice chunks: interior vertices of a three-component mask carry doubled BCC points of both
// cosets (odd ones never zero), curve vertices and masks with a dropped component scalar values.
TEST(CoefficientCoder, RoundTripsLatticeChunksAndDecodesPrefixes) {
  std::mt19937 rng(12);
  std::geometric_distribution<int> mag(0.3);
  for (const codec::ComponentMask mask : {codec::ComponentMask{7, 7, true}, codec::ComponentMask{3, 7, true}}) {
    std::vector<codec::QuantizedDetail> q(5000);
    std::vector<codec::CoefficientContext> ctx(q.size());
    for (size_t i = 0; i < q.size(); ++i) {
      ctx[i].curve = i % 7 == 0;
      ctx[i].parent_class = static_cast<uint8_t>(i % 3);
      for (size_t c = 0; c < 3; ++c) ctx[i].parent_sign[c] = static_cast<int8_t>(static_cast<int>((i + c) % 5) - 2);  // every sign context
      const bool lattice = mask.lattice_vertex(ctx[i].curve);
      const bool odd = lattice && rng() % 3 == 0;
      for (int c = 0; c < 3; ++c) {
        int v = rng() % 3 == 0 ? mag(rng) : 0;
        if (i % 997 == 0) v = 100000 + static_cast<int>(i);  // escapes
        if (lattice) v = 2 * v + (odd ? 1 : 0);
        q[i][static_cast<size_t>(c)] = rng() % 2 ? v : -v;
      }
    }
    std::array<size_t, 3> exact{};
    ASSERT_NO_FATAL_FAILURE(check_chunk_round_trip(q, ctx, mask, exact));
    EXPECT_GT(exact[1], q.size() / 4);  // from half the bytes
  }
}

constexpr size_t kGoldenTileBytes = 347;
constexpr uint64_t kGoldenTileChecksum = 10231931321313496428ull;
constexpr size_t kGoldenLatticeTileBytes = 375;
constexpr uint64_t kGoldenLatticeTileChecksum = 4982878351534467728ull;

// The model's parameters round-trip through the index's blob, the lattice coming from the header;
// steps off the lattice step's eighth-octave grid are refused, and so are truncated or extended blobs.
TEST(TileCodec, CodingParametersRoundTrip) {
  Box3 box;
  box.add(Vec3d(-1, -2, -3));
  box.add(Vec3d(4, 5, 6));
  codec::CodingParams p = codec::coding_params(box, 3, 1e-9, std::vector<double>(4, 0.01));
  p = codec::at_quality(p, 37);
  p.curve_adjust = {{0, 5, codec::kDropped}, {-3, codec::kDropped, codec::kDropped}, {12, 0, 1}};
  for (const codec::Quantizer quantizer : {codec::Quantizer::scalar, codec::Quantizer::lattice}) {
    p.quantizer = quantizer;
    const std::vector<uint8_t> blob = codec::serialize_params(p);
    codec::CodingParams q;
    ASSERT_TRUE(codec::parse_params(blob, p.origin, p.lattice_step, q));
    EXPECT_EQ(q.levels, p.levels);
    EXPECT_EQ(q.quality, p.quality);
    EXPECT_EQ(q.steps, p.steps) << "bit for bit";
    EXPECT_EQ(q.curve_adjust, p.curve_adjust);
    EXPECT_EQ(q.quantizer, p.quantizer);
    for (size_t keep = 0; keep < blob.size(); ++keep) {
      if (quantizer == codec::Quantizer::lattice && keep + 1 == blob.size()) continue;  // the scalar blob
      EXPECT_FALSE(codec::parse_params(std::span<const uint8_t>(blob).first(keep), p.origin, p.lattice_step, q)) << keep;
    }
    std::vector<uint8_t> longer = blob;
    longer.push_back(7);
    EXPECT_FALSE(codec::parse_params(longer, p.origin, p.lattice_step, q));
    EXPECT_FALSE(codec::parse_params(blob, p.origin, 0.0, q));
  }
  codec::CodingParams off = p;
  off.steps[1][2] *= 1.01;
  EXPECT_THROW(codec::serialize_params(off), std::logic_error);
}

TEST(TileCodec, NonManifoldBasesDecodeEveryLevel) {
  // Four triangles on edge (0, 1): the decoder must count the base's edges as the subdivision does.
  codec::BaseTopology b;
  b.vertices = 6;
  b.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}, {1, 0, 5}};
  b.corner = {1, 1, 0, 0, 0, 0};
  for (uint64_t k : codec::boundary_edges(b.triangles)) b.curve_edges.push_back({k, 0});
  std::sort(b.curve_edges.begin(), b.curve_edges.end());
  const int levels = 3;
  const codec::SemiRegularMesh mesh = codec::subdivide(b, levels);
  EXPECT_EQ(codec::level_sizes(b.vertices, b.triangles, levels), mesh.level_end);
  codec::TileCoefficients t;
  t.topology = b;
  t.base = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0}, {0.5, 0, 1}, {0.5, 0, -1}};
  t.level_end = mesh.level_end;
  t.area = 1.5;
  for (int k = 1; k <= levels; ++k) {
    std::vector<Vec3f> d;
    for (uint32_t v = mesh.level_end[static_cast<size_t>(k - 1)]; v < mesh.level_end[static_cast<size_t>(k)]; ++v) {
      d.push_back(Vec3f(0.01f * static_cast<float>(v % 7), -0.02f * static_cast<float>(v % 3), 0.005f));
      t.on_curve.push_back(mesh.curve[v] >= 0);
    }
    t.details.push_back(d);
  }
  Box3 box;
  box.add(Vec3d(-1, -1, -1));
  box.add(Vec3d(2, 2, 2));
  const std::vector<double> area(levels + 1, 0.1);
  const codec::CodingParams params = codec::coding_params(box, levels, 1e-9, area);
  // Open loop: this golden is the format's; the closed-loop refit (an encoder-only choice) shows in
  // ModelCoder.FilesAreIdenticalForAnyThreadCount's.
  const codec::EncodedTile coded = codec::encode_tile(t, params, codec::StepAdjustments(levels, {0, 0, 0}), false, codec::Refit::open_loop);
  // Golden: any change of the tile format (or of the quantizer, the contexts, the range coder) shows
  // here first; update the value only with a container version change (docs/FORMAT.md), or for an
  // encoder-only change that every decoder reads unchanged (2026-12-18: the scalar rounding 0.375 ->
  // 0.5; 2026-12-25, container 9.0: dual-rate probabilities chosen per stream, adaptive magnitude
  // escapes: 436 -> 326 bytes; container 10.0: the same level's neighbours as contexts, 326 -> 347
  // bytes on this small tile of periodic details, where more contexts learn for longer; container
  // 11.0: the base's ranked candidates, "more" contexts, recent escapes and position order, 347 bytes
  // again on this base of 16 vertices).
  EXPECT_EQ(coded.bytes.size(), kGoldenTileBytes);
  EXPECT_EQ(checksum64(coded.bytes), kGoldenTileChecksum) << std::hex << checksum64(coded.bytes);
  // The same tile with the lattice quantizer (its interior vertices are lattice points).
  codec::CodingParams lattice_parameters = params;
  lattice_parameters.quantizer = codec::Quantizer::lattice;
  const codec::CodingParams& lattice_params = lattice_parameters;
  const codec::EncodedTile lattice = codec::encode_tile(t, lattice_params, codec::StepAdjustments(levels, {0, 0, 0}), false, codec::Refit::open_loop);
  EXPECT_EQ(lattice.bytes.size(), kGoldenLatticeTileBytes);
  EXPECT_EQ(checksum64(lattice.bytes), kGoldenLatticeTileChecksum) << checksum64(lattice.bytes);
  for (const auto& [tile, p] : {std::pair{&coded, &params}, std::pair{&lattice, &lattice_params}})
    for (int k = 0; k <= levels; ++k) {
      codec::DecodedTile d;
      std::string why;
      ASSERT_TRUE(codec::decode_tile(std::span<const uint8_t>(tile->bytes).first(tile->level_end[static_cast<size_t>(k)]), *p, levels, d, &why)) << why;
      EXPECT_EQ(d.complete_levels, k);
      EXPECT_EQ(d.mesh.positions.size(), mesh.level_end[static_cast<size_t>(k)]);
    }
}

TEST(TileCodec, RoundTripsPrefixesAndSeams) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const int levels = 4;
  const Remeshed r = remesh(path, dir, 12000, levels);
  const codec::CodingParams params = params_for(r, levels, 1e-12);
  Box3 box;
  for (const auto& p : r.model.patches)
    for (const Vec3f& q : p.result.mesh.positions) box.add(q);
  // Decoded curve vertices: exact position -> (tile, slot).
  std::map<std::array<float, 3>, std::set<std::pair<size_t, int32_t>>> seam_points;
  double previous_bits = 0;
  for (size_t t = 0; t < r.model.patches.size(); ++t) {
    const auto& p = r.model.patches[t];
    const codec::TileCoefficients tile = codec::analyse_patch(p.result.mesh, slots_of(p));
    // Serialization for the spill.
    std::vector<uint8_t> ser;
    tile.serialize(ser);
    codec::TileCoefficients back;
    ASSERT_TRUE(codec::TileCoefficients::deserialize(ser, back));
    EXPECT_EQ(back.level_end, tile.level_end);
    const codec::EncodedTile enc = codec::encode_tile(back, params, 1e-12 * std::pow(box.diagonal(), 4));
    ASSERT_EQ(enc.level_end.size(), static_cast<size_t>(levels) + 1);
    EXPECT_EQ(enc.level_end.back(), enc.bytes.size());
    previous_bits += enc.bytes.size() * 8.0;
    codec::DecodedTile full;
    std::string why;
    ASSERT_TRUE(codec::decode_tile(enc.bytes, params, levels, full, &why)) << why;
    EXPECT_EQ(full.complete_levels, levels);
    // Close to the remeshed surface: the decoded vertices sit near the originals (same numbering up to
    // the canonical renumbering: compare by nearest level-0 ... here through the error bound).
    EXPECT_LT(enc.level_error[0], 0.2 * box.diagonal());
    EXPECT_EQ(enc.level_error[static_cast<size_t>(levels)], 0.0f);
    for (int k = 1; k < levels; ++k) EXPECT_LE(enc.level_error[static_cast<size_t>(k)], enc.level_error[static_cast<size_t>(k - 1)] * 1.01 + 1e-9);
    // Every level boundary is a valid prefix; so is any cut.
    for (int k = 0; k <= levels; ++k) {
      codec::DecodedTile part;
      ASSERT_TRUE(codec::decode_tile(std::span<const uint8_t>(enc.bytes).first(enc.level_end[static_cast<size_t>(k)]), params, levels, part, &why)) << why;
      EXPECT_EQ(part.complete_levels, k);
      // The coarser levels' vertices decode exactly as in the full stream... except for the update
      // step, which the missing finer details would have undone: positions differ, counts agree.
      EXPECT_EQ(part.mesh.positions.size(), full.mesh.level_end[static_cast<size_t>(k)]);
    }
    for (size_t keep = enc.level_end[0]; keep < enc.bytes.size(); keep += 1 + enc.bytes.size() / 7) {
      codec::DecodedTile part;
      ASSERT_TRUE(codec::decode_tile(std::span<const uint8_t>(enc.bytes).first(keep), params, levels, part, &why)) << why;
      for (const Vec3f& q : part.mesh.positions) ASSERT_TRUE(std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z));
    }
    // Cut inside the base: a clean failure.
    codec::DecodedTile none;
    EXPECT_FALSE(codec::decode_tile(std::span<const uint8_t>(enc.bytes).first(enc.level_end[0] / 2), params, levels, none, &why));
    for (uint32_t v = 0; v < full.mesh.positions.size(); ++v)
      if (full.mesh.curve[v] >= 0) {
        const Vec3f& q = full.mesh.positions[v];
        seam_points[{q.x, q.y, q.z}].insert({t, full.mesh.curve[v]});
      }
  }
  // Every decoded seam vertex is also decoded, bit for bit, by the tile across the seam.
  size_t matched = 0, unmatched = 0;
  for (const auto& [pos, users] : seam_points) {
    bool on_seam = false;
    std::set<size_t> tiles;
    for (const auto& [t, slot] : users) {
      if (slot < (1 << 20)) on_seam = true;
      tiles.insert(t);
    }
    if (!on_seam) continue;
    if (tiles.size() >= 2) ++matched;
    else ++unmatched;
  }
  EXPECT_GT(matched, 300u);
  EXPECT_EQ(unmatched, 0u);
}

// The encoder's closed-loop refit (codec/detail_refit.h): at a rate where the allocation leaves the finest
// levels nearly empty, the decoded tiles lie nearer the remeshed surface than the open-loop coding's
// (0.37-0.42 dB nearer, vertex by vertex, when written), for about the same bytes, and the curve vertices (the seams) decode exactly as without it.
TEST(TileCodec, ClosedLoopRefitDecodesNearerTheRemesh) {
  OOC_SHARED_MESH(path, "bunny.ply");
  ScratchDir dir;
  const int levels = 4;
  const Remeshed r = remesh(path, dir, 12000, levels);
  Box3 box;
  for (const auto& p : r.model.patches)
    for (const Vec3f& q : p.result.mesh.positions) box.add(q);
  for (const double lambda : {1e-9, 1e-10}) {
    const codec::CodingParams params = params_for(r, levels, lambda);
    double error[2] = {0, 0};
    size_t bytes[2] = {0, 0}, curve_vertices = 0;
    for (const auto& p : r.model.patches) {
      const codec::TileCoefficients tile = codec::analyse_patch(p.result.mesh, slots_of(p));
      const codec::SemiRegularMesh mesh = codec::subdivide(tile.topology, levels);
      codec::WaveletCoefficients exact;
      exact.base = tile.base;
      for (const auto& level : tile.details) {
        std::vector<Vec3d> d;
        for (const Vec3f& x : level) d.push_back(Vec3d(x));
        exact.details.push_back(d);
      }
      const std::vector<Vec3d> remeshed = codec::ButterflyWavelet(mesh).inverse(exact, levels);
      codec::StepAdjustments adjust;
      codec::TileRateModel(tile, params).estimate(0, lambda * std::pow(box.diagonal(), 4), &adjust);
      codec::DecodedTile decoded[2];
      for (int w = 0; w < 2; ++w) {
        const codec::EncodedTile enc = codec::encode_tile(tile, params, adjust, false, w == 0 ? codec::Refit::open_loop : codec::Refit::closed_loop);
        bytes[w] += enc.bytes.size();
        std::string why;
        ASSERT_TRUE(codec::decode_tile(enc.bytes, params, levels, decoded[w], &why)) << why;
        ASSERT_EQ(decoded[w].mesh.positions.size(), remeshed.size());
        for (size_t v = 0; v < remeshed.size(); ++v) error[w] += squared_length(Vec3d(decoded[w].mesh.positions[v]) - remeshed[v]);
      }
      for (uint32_t v = 0; v < remeshed.size(); ++v)
        if (mesh.curve[v] >= 0) {
          ++curve_vertices;
          ASSERT_EQ(decoded[0].mesh.positions[v], decoded[1].mesh.positions[v]) << "a curve vertex moved";
        }
    }
    EXPECT_GT(curve_vertices, 500u);
    const double gain_db = 10 * std::log10(error[0] / error[1]);
    EXPECT_GT(gain_db, 0.25) << "lambda " << lambda << ": open loop " << error[0] << ", closed loop " << error[1];
    EXPECT_LT(double(bytes[1]), 1.1 * double(bytes[0])) << "lambda " << lambda;
    std::printf("lambda %g: closed loop %.2f dB nearer the remesh, %zu against %zu bytes\n", lambda, gain_db, bytes[1], bytes[0]);
  }
}

}  // namespace
}  // namespace ooc::test
