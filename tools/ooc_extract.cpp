// ooc-extract: decode a container (every tile at one level, or a prefix of every tile's stream) with
// the batch decoder (OpenCL or C++) and write the welded surface as one PLY.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <future>

#include "codec/model_coder.h"
#include "codec/model_remesh.h"
#include "kernels/batch_decoder.h"
#include "ooc/container.h"
#include "ooc/memory.h"
#include "ooc/mesh_io.h"
#include "ooc/mesh_stats.h"
#include "tools/tool_support.h"

int main(int argc, char** argv) {
  ooc::tools::prefer_huge_pages(argv);
  CLI::App app("Decode an ooc container into one PLY mesh, at a level or from a prefix of every tile.", "ooc-extract");
  std::string input, output;
  int level = ooc::codec::kMaxLevels;
  double fraction = 1.0;
  bool quiet = false;
  std::string device = "auto";
  app.add_option("input", input, "Container (.ooc)")->required();
  app.add_option("-o,--output", output, "Decoded mesh (PLY)")->required();
  auto* level_option = app.add_option("--level", level, "Level every tile shows (default: its finest)")->check(CLI::Range(0, ooc::codec::kMaxLevels));
  app.add_option("--bytes-fraction", fraction, "Decode only this fraction of every tile's bytes (a prefix)")
      ->check(ooc::tools::finite_range(0.0, 1.0))
      ->excludes(level_option);
  app.add_option("--device", device, "Decode with OpenCL (opencl), in C++ (cpu), or OpenCL when a device works (auto)")
      ->check(CLI::IsMember({"auto", "opencl", "cpu"}));
  uint64_t batch_triangles_most = uint64_t{1} << 22;
  app.add_option("--batch-triangles", batch_triangles_most,
                 "Most output triangles in one decoding batch (the decoder's memory grows with it; a larger tile is a batch alone)")
      ->check(CLI::Range(uint64_t{1}, uint64_t{1} << 31))
      ->capture_default_str();
  app.add_flag("-q,--quiet", quiet, "Print nothing on success");
  return ooc::tools::run(app, argc, argv, [&] {
    const double t0 = ooc::tools::now_seconds();
    const ooc::kernels::Selection selection = ooc::kernels::select_device(ooc::kernels::parse_device_choice(device));
    if (!quiet) std::printf("device: %s\n", selection.note.c_str());
    const double t_device = ooc::tools::now_seconds();
    const auto container = ooc::Container::open(input);
    const auto& entries = container->index().tiles;
    const auto params = ooc::codec::container_params(*container);
    const auto n = static_cast<uint32_t>(entries.size());
    // What each tile shows: its prefix, and the levels complete in it (for the seams across batches).
    std::vector<uint64_t> prefix(n);
    std::vector<int> complete(n);
    for (uint32_t t = 0; t < n; ++t) {
      const ooc::TileEntry& e = entries[t];
      // A prefix holds at least the base: nothing shows without it.
      const auto wanted = static_cast<uint64_t>(std::ceil(fraction * double(e.bytes())));
      prefix[t] = fraction < 1.0 ? std::clamp<uint64_t>(wanted, e.level_end[0], e.bytes()) : e.level_end[static_cast<size_t>(std::clamp(level, 0, e.levels()))];
      int k = 0;
      while (k < e.levels() && e.level_end[static_cast<size_t>(k) + 1] <= prefix[t]) ++k;
      complete[t] = k;
    }
    std::unique_ptr<ooc::kernels::OpenClBatchDecoder> opencl;
    if (selection.context) opencl = std::make_unique<ooc::kernels::OpenClBatchDecoder>(*selection.context);
    const double t_build = ooc::tools::now_seconds();
    // Batches of at most about --batch-triangles output triangles bound the decoder's memory.
    std::vector<std::pair<uint32_t, uint32_t>> batches;  // [first, last) tiles
    for (uint32_t first = 0; first < n;) {
      uint32_t last = first;
      uint64_t batch_triangles = 0;
      while (last < n && (last == first || batch_triangles < batch_triangles_most)) {
        const ooc::TileEntry& e = entries[last];
        batch_triangles += e.level_triangles[static_cast<size_t>(std::min(complete[last] + 1, e.levels()))];
        ++last;
      }
      batches.push_back({first, last});
      first = last;
    }
    struct Planned {
      ooc::kernels::BatchPlan plan;
      uint64_t bytes = 0;
      double seconds_read = 0, seconds_plan = 0;
    };
    auto plan_batch = [&](size_t b) {
      Planned out;
      const auto [first, last] = batches[b];
      const double t_batch = ooc::tools::now_seconds();
      std::vector<ooc::kernels::TileRequest> requests(last - first);
      for (uint32_t t = first; t < last; ++t) {
        ooc::kernels::TileRequest& r = requests[t - first];
        r.tile = t;
        r.max_level = level;
        r.neighbours = entries[t].neighbours;
        for (uint32_t other : r.neighbours) r.neighbour_levels.push_back(other < n ? complete[other] : -1);
        r.bytes = container->read_prefix(t, prefix[t]);
        out.bytes += r.bytes.size();
      }
      const double t1 = ooc::tools::now_seconds();
      out.plan = ooc::kernels::BatchPlan::build(requests, params, input);
      out.seconds_read = t1 - t_batch;
      out.seconds_plan = ooc::tools::now_seconds() - t1;
      return out;
    };
    std::vector<ooc::codec::SemiRegularMesh> meshes(n);
    ooc::codec::DecodedModel model;
    model.tile_levels.assign(n, 0);
    uint64_t bytes_read = 0, triangles = 0;
    double seconds_read = 0, seconds_plan = 0, seconds_waited = 0, seconds_decode = 0;
    // The next batch is read and planned on the host while this one decodes (a pipeline: on a GPU the
    // host is otherwise idle then; on PoCL's CPU device the two share the cores, and the plan's serial
    // parts and the decoder's fill each other's idle time). Two plans are alive at once at most.
    std::future<Planned> next;
    if (!batches.empty()) next = std::async(std::launch::async, plan_batch, size_t{0});
    for (size_t b = 0; b < batches.size(); ++b) {
      const auto [first, last] = batches[b];
      const double t_wait = ooc::tools::now_seconds();
      Planned current = next.get();
      const double t2 = ooc::tools::now_seconds();
      if (b + 1 < batches.size()) next = std::async(std::launch::async, plan_batch, b + 1);
      auto& plan = current.plan;
      const auto geometry = opencl ? opencl->decode(plan) : ooc::kernels::decode_batch_cpu(plan);
      const double t3 = ooc::tools::now_seconds();
      for (uint32_t t = first; t < last; ++t) {
        const auto& g = geometry[t - first];
        meshes[t] = ooc::kernels::with_positions(std::move(plan.meshes[t - first]), g);
        model.tile_levels[t] = g.shown_level;
        triangles += g.triangles.size() / 3;
      }
      bytes_read += current.bytes;
      seconds_read += current.seconds_read;
      seconds_plan += current.seconds_plan;
      seconds_waited += t2 - t_wait;
      seconds_decode += t3 - t2;
    }
    std::vector<const ooc::codec::SemiRegularMesh*> pointers;
    for (const auto& m : meshes) pointers.push_back(&m);
    const double t_welding = ooc::tools::now_seconds();
    uint64_t collapsed = 0;
    model.mesh = ooc::codec::weld_meshes(pointers, model.tile_levels, &collapsed);
    model.bytes_read = bytes_read;
    const double t_weld = ooc::tools::now_seconds();
    meshes = {};
    ooc::write_ply(output, model.mesh);
    if (quiet) return 0;
    std::vector<int> histogram(ooc::codec::kMaxLevels + 1, 0);
    for (int l : model.tile_levels) ++histogram[static_cast<size_t>(l)];
    std::printf("tiles: %zu; shown at level:", model.tile_levels.size());
    for (size_t k = 0; k < histogram.size(); ++k)
      if (histogram[k]) std::printf(" %zu:%d", k, histogram[k]);
    std::printf("\nread: %s of %s\n", ooc::format_bytes(model.bytes_read).c_str(), ooc::format_bytes(container->file_bytes()).c_str());
    // The plan's time that decoding did not hide (waiting for the next batch's read and plan), then all
    // of it: the first plus the decode is the whole decode's time.
    std::printf("time: device %.3f s, read %.4f s, plan (parse, base, topology) %.4f s not hidden (%.4f s in all), kernel build %.3f s, "
                "decode %.4f s (%.2f M triangles/s), weld %.4f s\n",
                t_device - t0, seconds_read, seconds_waited, seconds_plan, t_build - t_device, seconds_decode,
                1e-6 * double(triangles) / std::max(1e-9, seconds_decode), t_weld - t_welding);
    const double seconds = t_weld - t_device;
    const ooc::MeshStatistics st = ooc::compute_mesh_statistics(model.mesh);
    std::printf("output: %s, %zu vertices, %zu triangles; boundary edges %llu, non-manifold edges %llu, components %llu; "
                "%llu triangles dropped by the weld (seam pieces shorter than the lattice step)\n",
                output.c_str(), model.mesh.positions.size(), model.mesh.triangles.size(), static_cast<unsigned long long>(st.boundary_edges),
                static_cast<unsigned long long>(st.non_manifold_edges), static_cast<unsigned long long>(st.components),
                static_cast<unsigned long long>(collapsed));
    std::printf("time: %.2f s to decode; memory: peak %s\n", seconds, ooc::format_bytes(ooc::peak_rss_bytes()).c_str());
    return 0;
  });
}
