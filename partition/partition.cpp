// The partition's driver: the two passes over the input, the memory plan, the bucket and seam phases,
// and the assembly of patches, seams and the tile tree.
#include "partition/partition.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>
#include <numeric>
#include <unordered_map>

#include "ooc/error.h"
#include "ooc/memory.h"
#include "ooc/mesh_io.h"
#include "partition/internal.h"

namespace ooc::partition {

namespace {

constexpr size_t kSampleSize = size_t{1} << 18;     // 1000 points per bucket at 255 buckets
constexpr uint64_t kBaseline = uint64_t{24} << 20;   // code, libraries, thread stacks, reader window (~15 MiB measured)
constexpr uint64_t kBytesPerBucketFace = 160;        // working set of build_bucket per face (~115 measured)
constexpr uint32_t kMaxChunk = 64 << 10, kMinChunk = 16 << 10;  // spill chunks (smaller with many streams)
// Buckets are the unit of parallel work of the patches phase: besides the memory's limit, a bucket
// holds at most this many patches' faces, so that a model of a few million faces is cut on every
// core, not in one bucket on one (the 2M sphere: 1.42 s on one or two threads). This cap is not
// derived from the thread count (the memory's limit is, per thread), so models that fit the budget
// are cut the same on any machine.
constexpr uint64_t kPatchesPerBucket = 8;

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// Vertex -> bucket, one byte per vertex (two beyond 255 buckets).
class BucketTable {
 public:
  void reset(uint64_t vertices, uint32_t buckets) {
    wide_ = buckets > 255;
    if (wide_) wide_table_.reset(new uint16_t[vertices]);
    else narrow_.reset(new uint8_t[vertices]);
    size_ = vertices;
  }
  void set(uint32_t v, uint32_t b) {
    if (wide_) wide_table_[v] = static_cast<uint16_t>(b);
    else narrow_[v] = static_cast<uint8_t>(b);
  }
  uint32_t get(uint32_t v) const { return wide_ ? wide_table_[v] : narrow_[v]; }
  void release() {
    narrow_.reset();
    wide_table_.reset();
  }
  static uint64_t bytes(uint64_t vertices, uint32_t buckets) { return vertices * (buckets > 255 ? 2 : 1); }

 private:
  bool wide_ = false;
  uint64_t size_ = 0;
  std::unique_ptr<uint8_t[]> narrow_;
  std::unique_ptr<uint16_t[]> wide_table_;
};

struct StopReading {};
using FlatMapLite = std::unordered_map<uint32_t, uint32_t>;

// Pass 1: counts, bounding box and a reservoir sample of (bucket points of) vertex positions.
class SampleSink final : public MeshSink {
 public:
  explicit SampleSink(double tolerance) : tolerance_(tolerance) { sample.reserve(kSampleSize); }
  MeshHeader header;
  std::vector<Vec3f> sample;
  uint64_t vertices = 0, triangles = 0;
  Box3 box;
  bool stop_at_faces = false;
  Progress* progress = nullptr;

  void on_header(const MeshHeader& h) override {
    header = h;
    // A PLY whose vertices come first needs no more than its vertex element here.
    stop_at_faces = h.format != MeshFormat::obj && !h.faces_before_vertices && h.face_count != kUnknownCount;
  }
  void on_vertices(uint64_t, std::span<const float> xyz) override {
    for (size_t i = 0; i + 2 < xyz.size(); i += 3) {
      const Vec3f p = bucket_point(Vec3f{xyz[i], xyz[i + 1], xyz[i + 2]}, tolerance_);
      box.add(p);
      if (sample.size() < kSampleSize) {
        sample.push_back(p);
      } else {
        rng_ ^= rng_ << 13;
        rng_ ^= rng_ >> 7;
        rng_ ^= rng_ << 17;
        const uint64_t j = rng_ % (vertices + 1);
        if (j < kSampleSize) sample[j] = p;
      }
      ++vertices;
    }
    if (progress) progress->advance(xyz.size() / 3);
  }
  void on_triangles(std::span<const uint32_t> idx) override {
    if (stop_at_faces) throw StopReading{};
    triangles += idx.size() / 3;
  }

 private:
  double tolerance_;
  uint64_t rng_ = 0x9e3779b97f4a7c15ull;  // fixed: the partition is deterministic
};

// Pass 2 (and 3): vertices to their buckets, faces to the bucket of most of their vertices.
class DistributeSink final : public MeshSink {
 public:
  DistributeSink(Work& work, BucketTable& table, bool take_vertices, bool take_triangles)
      : work_(work), table_(table), take_vertices_(take_vertices), take_triangles_(take_triangles),
        per_bucket_vertices_(work.buckets), per_bucket_faces_(work.buckets), per_bucket_requests_(work.buckets) {}

  uint64_t triangles = 0, repeated_index = 0;
  Progress* progress = nullptr;

  void on_vertices(uint64_t first, std::span<const float> xyz) override {
    if (!take_vertices_) return;
    const size_t n = xyz.size() / 3;
    for (size_t i = 0; i < n; ++i) {
      const Vec3f p{xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]};
      const auto id = static_cast<uint32_t>(first + i);
      const uint32_t b = work_.coarse.leaf_of(bucket_point(p, work_.options.weld_tolerance));
      table_.set(id, b);
      per_bucket_vertices_[b].push_back({id, p.x, p.y, p.z});
    }
    flush(per_bucket_vertices_, *work_.vertices);
  }

  void on_triangles(std::span<const uint32_t> idx) override {
    if (!take_triangles_) return;
    const size_t n = idx.size() / 3;
    for (size_t t = 0; t < n; ++t) {
      const uint32_t a = idx[3 * t], b = idx[3 * t + 1], c = idx[3 * t + 2];
      ++triangles;
      if (a == b || b == c || a == c) {
        ++repeated_index;
        continue;
      }
      const uint32_t ba = table_.get(a), bb = table_.get(b), bc = table_.get(c);
      // The bucket most corners are in; with three different buckets, that of the smallest vertex id
      // (so that the choice does not depend on the corner order).
      uint32_t k;
      if (ba == bb || ba == bc) k = ba;
      else if (bb == bc) k = bb;
      else k = table_.get(std::min({a, b, c}));
      per_bucket_faces_[k].push_back({{a, b, c}});
      if (ba != k) per_bucket_requests_[ba].push_back({a, k});
      if (bb != k) per_bucket_requests_[bb].push_back({b, k});
      if (bc != k) per_bucket_requests_[bc].push_back({c, k});
    }
    flush(per_bucket_faces_, *work_.faces);
    flush(per_bucket_requests_, *work_.requests);
    if (progress) progress->advance(n);
  }

 private:
  template <class R>
  static void flush(std::vector<std::vector<R>>& per, SpillFile& spill) {
    for (uint32_t b = 0; b < per.size(); ++b) {
      if (per[b].empty()) continue;
      spill.append_many(b, per[b].data(), per[b].size());
      per[b].clear();
    }
  }

  Work& work_;
  BucketTable& table_;
  bool take_vertices_, take_triangles_;
  std::vector<std::vector<VertexRecord>> per_bucket_vertices_;
  std::vector<std::vector<FaceRecord>> per_bucket_faces_;
  std::vector<std::vector<RequestRecord>> per_bucket_requests_;
};

std::string budget_message(uint64_t needed, uint64_t limit, const std::string& why) {
  return "--memory " + format_bytes(limit) + " is too small for this input: " + why + " needs at least " +
         format_bytes(needed);
}

// A patch read from the blob file: global ids, positions, triangles.
struct PatchData {
  std::vector<uint32_t> global;
  std::vector<Vec3f> position;
  std::vector<Triangle> tris;
};

PatchData read_patch_blob(const BlobFile& blobs, const BlobFile::Handle& h) {
  std::vector<uint8_t> bytes;
  blobs.read(h, bytes);
  PatchData p;
  uint32_t header[2];
  if (bytes.size() < 8) fail(ErrorKind::corrupt, "partition: truncated patch");
  std::memcpy(header, bytes.data(), 8);
  const uint32_t nv = header[0], nt = header[1];
  if (bytes.size() != 8 + size_t{nv} * 16 + size_t{nt} * 12) fail(ErrorKind::corrupt, "partition: patch of a bad size");
  p.global.resize(nv);
  p.position.resize(nv);
  p.tris.resize(nt);
  const uint8_t* r = bytes.data() + 8;
  std::memcpy(p.global.data(), r, size_t{nv} * 4);
  r += size_t{nv} * 4;
  std::memcpy(p.position.data(), r, size_t{nv} * 12);
  r += size_t{nv} * 12;
  std::memcpy(p.tris.data(), r, size_t{nt} * 12);
  return p;
}

BlobFile::Handle write_patch_blob(BlobFile& blobs, const PatchData& p) {
  std::vector<uint8_t> blob(8 + p.global.size() * 16 + p.tris.size() * 12);
  const uint32_t header[2] = {static_cast<uint32_t>(p.global.size()), static_cast<uint32_t>(p.tris.size())};
  uint8_t* w = blob.data();
  std::memcpy(w, header, 8);
  w += 8;
  std::memcpy(w, p.global.data(), p.global.size() * 4);
  w += p.global.size() * 4;
  std::memcpy(w, p.position.data(), p.position.size() * 12);
  w += p.position.size() * 12;
  std::memcpy(w, p.tris.data(), p.tris.size() * 12);
  return blobs.append(blob.data(), blob.size());
}

// Boundary edges (one face in the patch) and edge-connected components of a patch.
void measure_patch(const PatchData& p, PatchInfo& info) {
  struct Edge {
    uint64_t key;
    uint32_t tri;
  };
  std::vector<Edge> e;
  e.reserve(3 * p.tris.size());
  for (size_t t = 0; t < p.tris.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = p.tris[t][k], b = p.tris[t][(k + 1) % 3];
      e.push_back({(uint64_t{std::min(a, b)} << 32) | std::max(a, b), static_cast<uint32_t>(t)});
    }
  std::sort(e.begin(), e.end(), [](const Edge& x, const Edge& y) { return x.key != y.key ? x.key < y.key : x.tri < y.tri; });
  std::vector<uint32_t> parent(p.tris.size());
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&parent](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  info.boundary_edges = 0;
  size_t i = 0;
  while (i < e.size()) {
    size_t j = i + 1;
    while (j < e.size() && e[j].key == e[i].key) {
      const uint32_t a = find(e[j].tri), b = find(e[i].tri);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
      ++j;
    }
    if (j - i == 1) ++info.boundary_edges;
    i = j;
  }
  info.components = 0;
  for (size_t t = 0; t < parent.size(); ++t) info.components += find(static_cast<uint32_t>(t)) == t;
  info.faces = static_cast<uint32_t>(p.tris.size());
  info.vertices = static_cast<uint32_t>(p.global.size());
  info.box = Box3{};
  for (const Vec3f& v : p.position) info.box.add(v);
  info.area = 0;
  for (const Triangle& t : p.tris)
    info.area += 0.5 * length(cross(Vec3d(p.position[t[1]]) - Vec3d(p.position[t[0]]), Vec3d(p.position[t[2]]) - Vec3d(p.position[t[0]])));
}

// Patches far below the size limit (fragments left where a bucket border cuts a surface) join the
// neighbour they share most seam edges with, when it has room. Returns the numbering that maps every
// patch to the survivor it joined, compacted to final ids, and rewrites the survivors' blobs.
PatchNumbering merge_fragments(Work& work, std::vector<BucketResult>& results, uint32_t patch_faces) {
  PatchNumbering numbering;
  const auto nb = static_cast<uint32_t>(results.size());
  numbering.first_of_bucket.assign(nb + 1, 0);
  for (uint32_t b = 0; b < nb; ++b)
    numbering.first_of_bucket[b + 1] = numbering.first_of_bucket[b] + static_cast<uint32_t>(results[b].patches.size());
  const uint32_t total = numbering.first_of_bucket[nb];
  numbering.final_id.resize(total);
  std::iota(numbering.final_id.begin(), numbering.final_id.end(), 0u);
  numbering.survivor = numbering.final_id;
  std::vector<PatchInfo*> info(total);
  std::vector<uint32_t> bucket_of(total);
  for (uint32_t b = 0; b < nb; ++b)
    for (uint32_t l = 0; l < results[b].patches.size(); ++l) {
      info[numbering.first_of_bucket[b] + l] = &results[b].patches[l];
      bucket_of[numbering.first_of_bucket[b] + l] = b;
    }
  const auto adjacency = count_pair_adjacency(work, numbering);
  // Neighbours of each patch, both directions.
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> neighbours(total);
  for (const auto& [key, shared] : adjacency) {
    const auto p = static_cast<uint32_t>(key >> 32), q = static_cast<uint32_t>(key);
    neighbours[p].push_back({q, shared});
    neighbours[q].push_back({p, shared});
  }
  std::vector<uint32_t> root(total), size(total);
  std::iota(root.begin(), root.end(), 0u);
  for (uint32_t i = 0; i < total; ++i) size[i] = info[i]->faces;
  auto find = [&](uint32_t x) {
    while (root[x] != x) x = root[x] = root[root[x]];
    return x;
  };
  std::vector<uint32_t> small;
  for (uint32_t i = 0; i < total; ++i)
    if (info[i]->faces < patch_faces / 4) small.push_back(i);
  std::sort(small.begin(), small.end(), [&](uint32_t a, uint32_t b) { return size[a] != size[b] ? size[a] < size[b] : a < b; });
  bool merged_any = false;
  for (uint32_t p : small) {
    const uint32_t rp = find(p);
    if (rp != p || size[p] >= patch_faces / 4) continue;  // already joined, or grown
    uint32_t best = UINT32_MAX, best_shared = 0;
    for (const auto& [q, shared] : neighbours[p]) {
      const uint32_t rq = find(q);
      if (rq == rp || size[rq] + size[rp] > patch_faces) continue;
      if (shared > best_shared || (shared == best_shared && rq < best)) {
        best = rq;
        best_shared = shared;
      }
    }
    if (best == UINT32_MAX) continue;
    root[rp] = best;
    size[best] += size[rp];
    merged_any = true;
  }
  if (!merged_any) return numbering;
  // Survivors keep their order; merged patches disappear.
  std::vector<std::vector<uint32_t>> members(total);
  for (uint32_t i = 0; i < total; ++i) members[find(i)].push_back(i);
  std::vector<uint32_t> compact(total, UINT32_MAX);
  uint32_t next = 0;
  numbering.survivor.clear();
  for (uint32_t i = 0; i < total; ++i)
    if (find(i) == i) {
      compact[i] = next++;
      numbering.survivor.push_back(i);
    }
  for (uint32_t i = 0; i < total; ++i) numbering.final_id[i] = compact[find(i)];
  for (uint32_t r = 0; r < total; ++r) {
    if (members[r].size() < 2) continue;
    // Concatenate the members' triangles; shared vertices (same global id) become one.
    PatchData merged;
    FlatMapLite local;
    for (uint32_t m : members[r]) {
      const uint32_t b = bucket_of[m], l = m - numbering.first_of_bucket[b];
      const PatchData part = read_patch_blob(*work.patches, results[b].blobs[l]);
      std::vector<uint32_t> map(part.global.size());
      for (size_t v = 0; v < part.global.size(); ++v) {
        auto [it, inserted] = local.emplace(part.global[v], static_cast<uint32_t>(merged.global.size()));
        if (inserted) {
          merged.global.push_back(part.global[v]);
          merged.position.push_back(part.position[v]);
        }
        map[v] = it->second;
      }
      for (const Triangle& t : part.tris) merged.tris.push_back({map[t[0]], map[t[1]], map[t[2]]});
    }
    const uint32_t b = bucket_of[r], l = r - numbering.first_of_bucket[b];
    results[b].blobs[l] = write_patch_blob(*work.patches, merged);
    measure_patch(merged, results[b].patches[l]);
  }
  return numbering;
}

}  // namespace

struct Partition::Impl {
  Work work;
  std::vector<PatchInfo> patches;
  std::vector<BlobFile::Handle> blobs;
  std::vector<Seam> seams;
  std::vector<TreeNode> tree;
  Stats stats;
};

Partition::Partition(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Partition::~Partition() = default;
const std::vector<PatchInfo>& Partition::patches() const { return impl_->patches; }
const std::vector<Seam>& Partition::seams() const { return impl_->seams; }
const std::vector<TreeNode>& Partition::tree() const { return impl_->tree; }
const Stats& Partition::stats() const { return impl_->stats; }

Patch Partition::load_patch(uint32_t id) const {
  if (id >= impl_->blobs.size()) fail(ErrorKind::invalid_argument, "patch " + std::to_string(id) + " does not exist");
  std::vector<uint8_t> bytes;
  impl_->work.patches->read(impl_->blobs[id], bytes);
  Patch p;
  p.id = id;
  uint32_t header[2];
  std::memcpy(header, bytes.data(), 8);
  const uint32_t nv = header[0], nt = header[1];
  if (bytes.size() != 8 + size_t{nv} * 16 + size_t{nt} * 12) fail(ErrorKind::corrupt, "patch " + std::to_string(id) + ": bad size");
  p.global_ids.resize(nv);
  p.positions.resize(nv);
  p.triangles.resize(nt);
  const uint8_t* r = bytes.data() + 8;
  std::memcpy(p.global_ids.data(), r, size_t{nv} * 4);
  r += size_t{nv} * 4;
  std::memcpy(p.positions.data(), r, size_t{nv} * 12);
  r += size_t{nv} * 12;
  std::memcpy(p.triangles.data(), r, size_t{nt} * 12);
  return p;
}

std::unique_ptr<Partition> Partition::build(const std::string& input, const Options& options) {
  auto impl = std::make_unique<Impl>();
  Work& work = impl->work;
  Stats& st = impl->stats;
  work.options = options;
  Progress quiet;
  Progress& progress = options.progress ? *options.progress : quiet;
  if (options.patch_faces < 16 || options.patch_faces > (1u << 24))
    fail(ErrorKind::invalid_argument, "--patch-faces " + std::to_string(options.patch_faces) + ": between 16 and 16777216");
  if (!(options.weld_tolerance >= 0) || !std::isfinite(options.weld_tolerance))
    fail(ErrorKind::invalid_argument, "weld tolerance must be finite and >= 0");
  st.memory_limit = options.memory_bytes;
  if (options.memory_bytes < kBaseline + (uint64_t{8} << 20))
    fail(ErrorKind::resource, budget_message(kBaseline + (8 << 20), options.memory_bytes, "the program itself"));

  // --- pass 1
  double t0 = now();
  SampleSink sampler(options.weld_tolerance);
  sampler.progress = &progress;
  {
    const MeshHeader h = read_mesh_header(input);
    progress.stage("sample", h.vertex_count != kUnknownCount ? h.vertex_count : 0, "vertices");
  }
  MeshReadStats rs1;
  try {
    rs1 = read_mesh(input, sampler);
  } catch (const StopReading&) {
    rs1.bytes = 0;  // counted below from the file size fraction actually needed
  }
  progress.end_stage();
  throw_if_interrupted();
  st.passes = 1;
  const uint64_t vertices = sampler.vertices;
  const uint64_t triangles_estimate = sampler.stop_at_faces ? sampler.header.face_count : sampler.triangles;
  st.seconds_pass1 = now() - t0;

  // --- the plan
  const int threads = std::max(1, tbb::this_task_arena::max_concurrency());
  work.hash_streams = 64;
  uint32_t buckets = 1;
  uint64_t fixed = 0, per_task = 0;
  uint32_t chunk = kMaxChunk;
  for (int iteration = 0; iteration < 6; ++iteration) {
    const uint64_t table = BucketTable::bytes(vertices, buckets);
    // Spill buffers written at the same time: vertices, faces, requests (pass 2), or the foreign and
    // requested answers (requests phase), or edges, incidences and seam edges (buckets, seams). Their
    // chunks shrink when there are many streams, down to 16 KiB.
    const uint64_t streams = std::max<uint64_t>(3ull * buckets, 2ull * buckets + 3ull * work.hash_streams);
    chunk = static_cast<uint32_t>(std::clamp<uint64_t>(options.memory_bytes / 16 / streams, kMinChunk, kMaxChunk));
    const uint64_t spill_buffers = streams * chunk;
    fixed = kBaseline + table + spill_buffers + sizeof(Vec3f) * kSampleSize;
    if (fixed + threads * 4ull * options.patch_faces * kBytesPerBucketFace >= options.memory_bytes)
      fail(ErrorKind::resource,
           budget_message(fixed + threads * 4ull * options.patch_faces * kBytesPerBucketFace, options.memory_bytes,
                          std::to_string(vertices) + " vertices in " + std::to_string(buckets) + " buckets"));
    per_task = (options.memory_bytes - fixed) / static_cast<uint64_t>(threads);
    uint64_t cap = per_task / kBytesPerBucketFace;
    cap = std::min(cap, kPatchesPerBucket * options.patch_faces);
    if (options.max_bucket_faces > 0) cap = std::min(cap, options.max_bucket_faces);
    const auto wanted = static_cast<uint32_t>(std::min<uint64_t>(65535, (triangles_estimate * 5 / 4 + cap - 1) / std::max<uint64_t>(cap, 1)));
    if (wanted <= buckets) break;
    buckets = wanted;
  }
  if (buckets >= 65535 || per_task / kBytesPerBucketFace < 4ull * options.patch_faces)
    fail(ErrorKind::resource, budget_message(fixed + threads * 4ull * options.patch_faces * kBytesPerBucketFace,
                                             options.memory_bytes, "a bucket of four patches per thread"));
  const uint32_t kChunk = chunk;
  work.buckets = std::max<uint32_t>(buckets, 1);
  st.buckets = work.buckets;
  st.memory_planned = fixed + per_task * static_cast<uint64_t>(threads);
  work.coarse = CoarseTree(std::move(sampler.sample), work.buckets);
  std::vector<Vec3f>().swap(sampler.sample);

  // --- pass 2 (and 3)
  t0 = now();
  const std::string parent = options.temp_dir.empty() ? std::string(".") : options.temp_dir;
  work.dir = std::make_unique<TempDir>(parent, "ooc-partition");
  const uint32_t nb = work.buckets, hs = work.hash_streams;
  work.vertices = std::make_unique<SpillFile>(work.dir->file("vertices"), nb, sizeof(VertexRecord), kChunk);
  work.faces = std::make_unique<SpillFile>(work.dir->file("faces"), nb, sizeof(FaceRecord), kChunk);
  work.requests = std::make_unique<SpillFile>(work.dir->file("requests"), nb, sizeof(RequestRecord), kChunk);
  BucketTable table;
  table.reset(vertices, nb);
  const bool faces_first = sampler.header.faces_before_vertices;
  MeshReadStats rs2, rs3;
  {
    DistributeSink sink(work, table, true, !faces_first);
    sink.progress = &progress;
    progress.stage("distribute", triangles_estimate);
    rs2 = read_mesh(input, sink);
    st.passes = 2;
    if (faces_first) {
      DistributeSink faces(work, table, false, true);
      faces.progress = &progress;
      rs3 = read_mesh(input, faces);
      st.passes = 3;
      st.dropped_repeated_index = faces.repeated_index;
    } else {
      st.dropped_repeated_index = sink.repeated_index;
    }
    progress.end_stage();
  }
  table.release();
  st.input_vertices = rs2.vertices;
  st.input_triangles = rs2.triangles;
  st.input_short_faces = rs2.short_faces;
  st.input_strip_degenerates = rs2.strip_degenerates;
  st.bytes_read = rs2.bytes + rs3.bytes + (rs1.bytes ? rs1.bytes : static_cast<uint64_t>(12) * vertices);
  work.vertices->finish();
  work.faces->finish();
  work.requests->finish();
  release_free_memory();
  st.seconds_pass2 = now() - t0;
  throw_if_interrupted();

  // --- buckets: answer requests, then cut patches
  t0 = now();
  work.foreign = std::make_unique<SpillFile>(work.dir->file("foreign"), nb, sizeof(ForeignRecord), kChunk);
  work.requested = std::make_unique<SpillFile>(work.dir->file("requested"), nb, sizeof(uint32_t), kChunk);
  progress.stage("requests", nb, "buckets");
  tbb::parallel_for(uint32_t{0}, nb, [&](uint32_t b) {
    throw_if_interrupted();
    serve_requests(work, b);
    progress.advance(1);
  });
  progress.end_stage();
  auto account = [&st](const std::unique_ptr<SpillFile>& f) {
    st.spill_bytes_written += f->compressed_bytes();
    st.spill_bytes_raw += f->raw_bytes();
  };
  account(work.vertices);
  account(work.faces);
  account(work.requests);
  work.requests.reset();
  work.foreign->finish();
  work.requested->finish();
  release_free_memory();

  work.edges = std::make_unique<SpillFile>(work.dir->file("edges"), hs, sizeof(EdgeRecord), kChunk);
  work.incidences = std::make_unique<SpillFile>(work.dir->file("incidences"), hs, sizeof(IncidenceRecord), kChunk);
  work.patches = std::make_unique<BlobFile>(work.dir->file("patches"));
  std::vector<BucketResult> results(nb);
  progress.stage("patches", st.input_triangles);
  tbb::parallel_for(
      tbb::blocked_range<uint32_t>(0, nb, 1),
      [&](const tbb::blocked_range<uint32_t>& range) {
        for (uint32_t b = range.begin(); b != range.end(); ++b) {
          throw_if_interrupted();
          results[b] = build_bucket(work, b);
          progress.advance(work.faces->records(b));
        }
      },
      tbb::simple_partitioner());
  progress.end_stage();
  release_free_memory();
  account(work.foreign);
  account(work.requested);
  work.faces.reset();
  work.vertices.reset();
  work.foreign.reset();
  work.requested.reset();
  work.edges->finish();
  st.seconds_buckets = now() - t0;
  throw_if_interrupted();

  // --- fragments, then seams
  t0 = now();
  const PatchNumbering numbering = merge_fragments(work, results, options.patch_faces);
  work.seam_edges = std::make_unique<SpillFile>(work.dir->file("seam-edges"), hs, sizeof(SeamEdgeRecord), kChunk);
  progress.stage("seams", 0, "steps");
  SeamResult seams = build_seams(work, numbering);
  progress.end_stage();
  account(work.edges);
  account(work.incidences);
  account(work.seam_edges);
  st.spill_bytes_written += work.patches->compressed_bytes();
  st.spill_bytes_raw += work.patches->raw_bytes();
  work.edges.reset();
  work.incidences.reset();
  work.seam_edges.reset();

  // --- assembly: final patch ids (bucket order, merged fragments removed)
  const uint32_t patch_count =
      numbering.final_id.empty() ? 0 : *std::max_element(numbering.final_id.begin(), numbering.final_id.end()) + 1;
  impl->patches.resize(patch_count);
  impl->blobs.resize(patch_count);
  // Tree: the coarse nodes, then each bucket's fine nodes.
  const std::vector<KdNode>& coarse = work.coarse.nodes();
  std::vector<TreeNode>& tree = impl->tree;
  tree.resize(coarse.size());
  std::vector<uint32_t> bucket_root(nb, 0);
  for (size_t n = 0; n < coarse.size(); ++n) {
    tree[n].split_axis = coarse[n].axis;
    tree[n].split_value = coarse[n].split;
    if (coarse[n].leaf < 0) {
      tree[n].children = {static_cast<uint32_t>(coarse[n].left), static_cast<uint32_t>(coarse[n].right)};
      tree[static_cast<size_t>(coarse[n].left)].parent = static_cast<int32_t>(n);
      tree[static_cast<size_t>(coarse[n].right)].parent = static_cast<int32_t>(n);
    }
  }
  for (size_t n = 0; n < coarse.size(); ++n) {
    if (coarse[n].leaf < 0) continue;
    const auto b = static_cast<uint32_t>(coarse[n].leaf);
    const auto offset = static_cast<uint32_t>(tree.size());
    bucket_root[b] = offset;
    for (TreeNode node : results[b].nodes) {
      for (uint32_t& c : node.children) c += offset;
      node.patches.clear();  // refilled below with the surviving patches
      node.parent = node.parent < 0 ? static_cast<int32_t>(n) : node.parent + static_cast<int32_t>(offset);
      tree.push_back(std::move(node));
    }
    tree[n].children = {offset};
  }
  for (uint32_t b = 0; b < nb; ++b) {
    BucketResult& r = results[b];
    for (uint32_t l = 0; l < r.patches.size(); ++l) {
      const uint32_t index = numbering.first_of_bucket[b] + l;
      const uint32_t fin = numbering.final_id[index];
      if (numbering.survivor[fin] != index) continue;  // merged into another patch
      PatchInfo p = std::move(r.patches[l]);
      p.id = fin;
      p.tree_node += bucket_root[b];
      tree[p.tree_node].patches.push_back(fin);
      impl->blobs[fin] = r.blobs[l];
      impl->patches[fin] = std::move(p);
    }
    st.dropped_degenerate_after_weld += r.dropped_degenerate_after_weld;
    st.dropped_duplicate += r.dropped_duplicate;
    st.welded_vertices += r.welded;
    st.kept_triangles += r.kept;
    st.unreferenced_vertices += r.unreferenced;
    st.non_manifold_edges += r.non_manifold_edges;
  }
  for (const PatchInfo& p : impl->patches) st.patch_boundary_edges += p.boundary_edges;
  // Boxes bottom-up (children always follow their parent).
  for (size_t n = tree.size(); n-- > 0;) {
    TreeNode& node = tree[n];
    node.box = Box3{};
    for (uint32_t p : node.patches) node.box.add(impl->patches[p].box);
    for (uint32_t c : node.children) node.box.add(tree[c].box);
  }
  // Seams: sorted, numbered.
  std::sort(seams.seams.begin(), seams.seams.end(), [](const Seam& a, const Seam& b) {
    if (a.patches[0] != b.patches[0]) return a.patches[0] < b.patches[0];
    if (a.patches[1] != b.patches[1]) return a.patches[1] < b.patches[1];
    return a.vertices < b.vertices;
  });
  for (uint32_t s = 0; s < seams.seams.size(); ++s) {
    seams.seams[s].id = s;
    impl->patches[seams.seams[s].patches[0]].seams.push_back(s);
    impl->patches[seams.seams[s].patches[1]].seams.push_back(s);
  }
  impl->seams = std::move(seams.seams);
  st.input_boundary_edges = seams.input_boundary_edges;
  st.non_manifold_edges += seams.non_manifold_edges;
  st.misoriented_seam_edges = seams.misoriented;
  st.seam_edges = seams.seam_edges;
  st.corners = seams.corners;
  st.seconds_seams = now() - t0;
  return std::unique_ptr<Partition>(new Partition(std::move(impl)));
}

std::vector<uint64_t> patch_size_histogram(const std::vector<PatchInfo>& patches, uint32_t patch_faces, int bins) {
  std::vector<uint64_t> h(static_cast<size_t>(bins), 0);
  for (const PatchInfo& p : patches) {
    const auto bin = std::min<size_t>(static_cast<size_t>(bins) - 1, static_cast<size_t>(uint64_t{p.faces} * bins / std::max<uint32_t>(patch_faces, 1)));
    ++h[bin];
  }
  return h;
}

}  // namespace ooc::partition
