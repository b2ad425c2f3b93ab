// ooc-remesh: the whole model through the partition and the semi-regular remesher, seams welded,
// written as one semi-regular PLY, with statistics per level: vertices (and their ratio to the
// input's), triangles, the share of triangles with a minimum angle >= 30 degrees and, unless
// --no-error, the remeshing error against the input (symmetric RMS and Hausdorff distance of
// ooc/surface_distance.h, PSNR = 20 log10(input box diagonal / RMS)).
#include <tbb/global_control.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "codec/model_remesh.h"
#include "ooc/error.h"
#include "ooc/io.h"
#include "ooc/memory.h"
#include "ooc/mesh_stats.h"
#include "ooc/surface_distance.h"
#include "partition/partition.h"
#include "tools/remesh_flags.h"
#include "tools/tool_support.h"

namespace {

// Histogram of the smallest angle of each triangle in 10-degree bins (0-10, ..., 50-60).
std::vector<uint64_t> min_angle_histogram(const ooc::TriangleMesh& m) {
  std::vector<uint64_t> h(6, 0);
  for (const ooc::Triangle& t : m.triangles) {
    const ooc::Vec3d p[3] = {ooc::Vec3d(m.positions[t[0]]), ooc::Vec3d(m.positions[t[1]]), ooc::Vec3d(m.positions[t[2]])};
    double smallest = 180;
    for (int k = 0; k < 3; ++k) {
      const ooc::Vec3d a = p[(k + 1) % 3] - p[k], b = p[(k + 2) % 3] - p[k];
      const double la = length(a), lb = length(b);
      const double angle = la > 0 && lb > 0 ? std::acos(std::clamp(dot(a, b) / (la * lb), -1.0, 1.0)) * 180.0 / 3.14159265358979 : 0;
      smallest = std::min(smallest, angle);
    }
    ++h[std::min<size_t>(5, static_cast<size_t>(smallest / 10))];
  }
  return h;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Remesh a mesh semi-regularly (partition, Lloyd relaxation, 1:4 levels) and write one PLY.", "ooc-remesh");
  std::string input, output, base_out, memory = "2G", tmp;
  int threads = 0;
  uint32_t patch_faces = 65536;
  bool quiet = false, no_error = false;
  std::string error_samples = "1M";
  app.add_option("input", input, "PLY or OBJ mesh")->required();
  app.add_option("-o,--output", output, "Semi-regular mesh (finest level), PLY")->required();
  app.add_option("--base", base_out, "Also write the base meshes (level 0), welded, as PLY");
  ooc::tools::RemeshFlags remesh;
  remesh.add_to(app);
  auto* patch_faces_option = app.add_option("--patch-faces", patch_faces, "Most faces per patch (with --levels auto and 5 levels: 4x as many, unless given)")->capture_default_str();
  app.add_option("--memory", memory, "Memory budget of the partition")->check(ooc::tools::byte_size_validator())->capture_default_str();
  app.add_option("--tmp", tmp, "Directory for temporary files (default: beside the output)");
  app.add_option("--threads", threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  app.add_flag("--no-error", no_error, "Skip the remeshing error per level (RMS, Hausdorff, PSNR against the input)");
  app.add_option("--error-samples", error_samples, "Samples per mesh for the remeshing error (1M, 2.5e6; 1 to 1e10)")
      ->capture_default_str();
  app.add_flag("-q,--quiet", quiet, "Print nothing on success");
  ooc::keep_freed_memory_for_reuse();
  return ooc::tools::run(app, argc, argv, [&] {
    std::unique_ptr<tbb::global_control> limit;
    if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
    ooc::CompareOptions compare;
    compare.samples = ooc::tools::parse_count(error_samples, "--error-samples");
    if (compare.samples < 1 || compare.samples > ooc::kMaxSamples)
      ooc::fail(ooc::ErrorKind::invalid_argument, "--error-samples: " + error_samples + " is outside [1, 1e10]");
    ooc::Progress progress(ooc::Progress::detect(quiet));
    const double t0 = ooc::tools::now_seconds();
    ooc::partition::Options po;
    po.memory_bytes = ooc::parse_byte_size(memory, "--memory");
    po.patch_faces = patch_faces;
    po.temp_dir = !tmp.empty() ? tmp : ooc::parent_directory(output);
    po.progress = &progress;
    if (!std::filesystem::is_directory(po.temp_dir))
      ooc::fail(ooc::ErrorKind::io, po.temp_dir + ": the temporary directory does not exist");
    remesh.resolve_surface_fit(true);
    auto chosen = remesh.choose_partition(input, po, patch_faces, patch_faces_option->count() > 0, quiet);
    const std::unique_ptr<ooc::partition::Partition> part = std::move(chosen.part);
    const ooc::codec::ModelRemeshOptions& mo = remesh.options;
    const int levels = mo.levels;
    progress.stage("remesh", part->patches().size(), "patches");
    const auto model = ooc::codec::remesh_model(*part, mo, [&](uint32_t) { progress.advance(1); });
    progress.end_stage();
    const ooc::TriangleMesh fine = ooc::codec::weld_level(model, levels);
    ooc::write_ply(output, fine);
    if (!base_out.empty()) ooc::write_ply(base_out, ooc::codec::weld_level(model, 0));
    const double seconds = ooc::tools::now_seconds() - t0;
    const uint64_t remesh_peak = ooc::peak_rss_bytes();  // before the error measurement adds the input and its tree
    if (quiet) return 0;
    const ooc::codec::RemeshSummary& s = model.summary;
    std::printf("patches: %zu (%u kept as input triangles, %u raw seams), base edge %.6g\n", model.patches.size(), s.fallbacks,
                s.raw_seams, s.base_edge);
    int lloyd = 0, repairs = 0;
    uint64_t ears_flipped = 0, ears_left = 0;
    for (const auto& p : model.patches) {
      lloyd += p.result.lloyd_iterations;
      repairs += p.result.repair_rounds;
      ears_flipped += p.result.ears_flipped;
      ears_left += p.result.ears_left;
      if (p.result.fallback) std::printf("  patch kept as input: %s\n", p.result.fallback_reason.c_str());
    }
    std::printf("base meshes: %d Lloyd iterations and %d repair rounds over all patches; %llu ears on seams flipped, %llu kept\n",
                lloyd, repairs, static_cast<unsigned long long>(ears_flipped), static_cast<unsigned long long>(ears_left));
    std::printf("features: %llu vertices snapped onto input vertices (--snap %g finest edges), %llu around them relaxed\n",
                static_cast<unsigned long long>(s.snapped), mo.snap_distance, static_cast<unsigned long long>(s.snap_relaxed));
    if (mo.normal_offsets) ooc::tools::print_normal_offsets_line(s.normal_placed, s.normal_carried, s.normal_restored, s.normal_rejected);
    if (mo.surface_fit) ooc::tools::print_surface_fit_line(s.surface_fitted, s.surface_held);
    // The remeshing error against the input, measured after the timing above (it is not part of the
    // remesher's cost). The input is read again in memory: the partition has welded and dropped faces.
    const double t1 = ooc::tools::now_seconds();
    ooc::TriangleMesh original;
    if (!no_error) {
      original = ooc::load_mesh(input);
      if (original.triangles.empty() || !(ooc::surface_area(original) > 0)) {
        std::printf("remeshing error: skipped (the input has no surface area)\n");
        no_error = true;
      }
    }
    const double input_vertices = static_cast<double>(part->stats().input_vertices);
    for (int k = 0; k <= levels; ++k) {
      const ooc::TriangleMesh m = k == levels ? fine : ooc::codec::weld_level(model, k);
      const auto a = min_angle_histogram(m);
      const double good = m.triangles.empty() ? 0 : 100.0 * (a[3] + a[4] + a[5]) / m.triangles.size();
      std::printf("level %d: %zu vertices (%.2fx input), %zu triangles, %.1f%% with min angle >= 30 degrees", k,
                  m.positions.size(), input_vertices > 0 ? m.positions.size() / input_vertices : 0.0, m.triangles.size(),
                  good);
      ooc::DistanceReport r;
      const bool measured = !no_error && !m.triangles.empty() && ooc::surface_area(m) > 0;
      if (measured) {
        ooc::CompareOptions here = compare;
        if (k == levels) here.regions = 1;  // where the finest level's error lies (ooc-compare --where)
        r = ooc::compare_meshes(original, m, here);
        if (std::isinf(r.psnr_rms))
          std::printf(", PSNR inf dB");
        else
          std::printf(", PSNR %.1f dB", r.psnr_rms);
        std::printf(", RMS %.3e, Hausdorff %.3e", r.rms_sym, r.hausdorff_sym);
      }
      std::printf("\n");
      if (measured && k == levels)
        for (const auto& [name, w] : {std::pair{"input -> remesh", &r.where_ab}, std::pair{"remesh -> input", &r.where_ba}})
          if (!w->regions.empty())
            std::printf("  %s: the worst 0.1%% of triangles hold %.1f%% of the squared distance, the worst 1%% %.1f%%; "
                        "the most, %.1f%%, around (%.6g, %.6g, %.6g)\n",
                        name, 100 * w->worst_0_1, 100 * w->worst_1, 100 * w->regions[0].share, w->regions[0].center.x,
                        w->regions[0].center.y, w->regions[0].center.z);
      std::fflush(stdout);
    }
    if (!no_error)
      std::printf("remeshing error: %.2f s (%llu samples per mesh, input box diagonal %.6g)\n",
                  ooc::tools::now_seconds() - t1, static_cast<unsigned long long>(compare.samples),
                  ooc::surface_bounds(original).diagonal());
    const ooc::MeshStatistics st = ooc::compute_mesh_statistics(fine);
    std::printf("input: %llu vertices, %llu triangles\n", static_cast<unsigned long long>(part->stats().input_vertices),
                static_cast<unsigned long long>(part->stats().kept_triangles));
    std::printf("output: boundary edges %llu, non-manifold edges %llu, euler %lld, components %llu\n",
                static_cast<unsigned long long>(st.boundary_edges), static_cast<unsigned long long>(st.non_manifold_edges),
                static_cast<long long>(st.euler_characteristic()), static_cast<unsigned long long>(st.components));
    std::printf("min angle histogram (0-10 ... 50-60 degrees):");
    const auto angles = min_angle_histogram(fine);
    uint64_t total = 0;
    for (auto a : angles) total += a;
    for (auto a : angles) std::printf(" %.1f%%", total ? 100.0 * a / total : 0.0);
    std::printf("\nvalence histogram:");
    for (size_t v = 0; v < st.valence_histogram.size(); ++v)
      if (st.valence_histogram[v]) std::printf(" %zu:%llu", v, static_cast<unsigned long long>(st.valence_histogram[v]));
    std::printf("\ntime: %.2f s, %.0f input faces/s, peak memory %s (before the error measurement)\n", seconds,
                part->stats().input_triangles / seconds, ooc::format_bytes(remesh_peak).c_str());
    return 0;
  });
}
