// ooc-extract: decode a container (every tile at one level, or a prefix of every tile's stream) with
// the batch decoder (OpenCL or C++) and write the welded surface as one PLY.
#include <cmath>
#include <cstdio>

#include "codec/model_coder.h"
#include "kernels/batch_decoder.h"
#include "ooc/container.h"
#include "ooc/memory.h"
#include "ooc/mesh_io.h"
#include "ooc/mesh_stats.h"
#include "tools/tool_support.h"

int main(int argc, char** argv) {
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
      ->check(CLI::Range(0.0, 1.0))
      ->excludes(level_option);
  app.add_option("--device", device, "Decode with OpenCL (opencl), in C++ (cpu), or OpenCL when a device works (auto)")
      ->check(CLI::IsMember({"auto", "opencl", "cpu"}));
  app.add_flag("-q,--quiet", quiet, "Print nothing on success");
  return ooc::tools::run(app, argc, argv, [&] {
    const double t0 = ooc::tools::now_seconds();
    const ooc::kernels::Selection selection = ooc::kernels::select_device(ooc::kernels::parse_device_choice(device));
    if (!quiet) std::printf("device: %s\n", selection.note.c_str());
    const double t_device = ooc::tools::now_seconds();
    const auto container = ooc::Container::open(input);
    const auto& entries = container->index().tiles;
    std::vector<ooc::kernels::TileRequest> requests(entries.size());
    uint64_t bytes_read = 0;
    for (uint32_t t = 0; t < entries.size(); ++t) {
      const ooc::TileEntry& e = entries[t];
      // A prefix holds at least the base: nothing shows without it.
      const auto wanted = static_cast<uint64_t>(std::ceil(fraction * double(e.bytes())));
      requests[t].tile = t;
      requests[t].max_level = level;
      requests[t].neighbours = e.neighbours;
      requests[t].bytes = fraction < 1.0 ? container->read_prefix(t, std::max<uint64_t>(e.level_end[0], wanted)) : container->read_levels(t, level);
      bytes_read += requests[t].bytes.size();
    }
    const double t_read = ooc::tools::now_seconds();
    const auto plan = ooc::kernels::BatchPlan::build(requests, ooc::codec::container_params(*container), input);
    requests = {};
    const double t_plan = ooc::tools::now_seconds();
    std::unique_ptr<ooc::kernels::OpenClBatchDecoder> opencl;
    if (selection.context) opencl = std::make_unique<ooc::kernels::OpenClBatchDecoder>(*selection.context);
    const double t_build = ooc::tools::now_seconds();
    const auto geometry = opencl ? opencl->decode(plan) : ooc::kernels::decode_batch_cpu(plan);
    const double t_decode = ooc::tools::now_seconds();
    ooc::codec::DecodedModel model;
    model.mesh = ooc::kernels::weld_geometry(plan, geometry);
    model.tile_levels = plan.shown_level;
    model.bytes_read = bytes_read;
    const double t_weld = ooc::tools::now_seconds();
    ooc::write_ply(output, model.mesh);
    if (quiet) return 0;
    uint64_t triangles = 0;
    for (const auto& g : geometry) triangles += g.triangles.size() / 3;
    std::vector<int> histogram(ooc::codec::kMaxLevels + 1, 0);
    for (int l : model.tile_levels) ++histogram[static_cast<size_t>(l)];
    std::printf("tiles: %zu; shown at level:", model.tile_levels.size());
    for (size_t k = 0; k < histogram.size(); ++k)
      if (histogram[k]) std::printf(" %zu:%d", k, histogram[k]);
    std::printf("\nread: %s of %s\n", ooc::format_bytes(model.bytes_read).c_str(), ooc::format_bytes(container->file_bytes()).c_str());
    std::printf("time: device %.3f s, read %.3f s, plan (parse, base, topology) %.3f s, kernel build %.3f s, decode %.3f s (%.2f M triangles/s), weld %.3f s\n",
                t_device - t0, t_read - t_device, t_plan - t_read, t_build - t_plan, t_decode - t_build,
                1e-6 * double(triangles) / std::max(1e-9, t_decode - t_build), t_weld - t_decode);
    const double seconds = t_weld - t_device;
    const ooc::MeshStatistics st = ooc::compute_mesh_statistics(model.mesh);
    std::printf("output: %s, %zu vertices, %zu triangles; boundary edges %llu, non-manifold edges %llu, components %llu\n", output.c_str(),
                model.mesh.positions.size(), model.mesh.triangles.size(), static_cast<unsigned long long>(st.boundary_edges),
                static_cast<unsigned long long>(st.non_manifold_edges), static_cast<unsigned long long>(st.components));
    std::printf("time: %.2f s to decode; memory: peak %s\n", seconds, ooc::format_bytes(ooc::peak_rss_bytes()).c_str());
    return 0;
  });
}
