// ooc-build: ingest a mesh of any size within a memory budget: the partition into patches, then per
// patch in the pool the semi-regular remeshing and the wavelet coding into the container
// (docs/ARCHITECTURE.md).
#include <tbb/global_control.h>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <sstream>

#include "codec/model_coder.h"
#include "codec/model_remesh.h"
#include "ooc/error.h"
#include "ooc/io.h"
#include "ooc/memory.h"
#include "ooc/mesh_io.h"
#include "partition/partition.h"
#include "tools/remesh_flags.h"
#include "tools/tool_support.h"

namespace {

// ooc-build --surface-fit auto: on from this --psnr target up (and for --rate and --quality).
constexpr double kSurfaceFitFromPsnr = 72;

using ooc::partition::Partition;

void dump_patches(const Partition& part, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) ooc::fail(ooc::ErrorKind::io, dir + ": cannot create the directory: " + ec.message());
  nlohmann::json manifest;
  manifest["patches"] = nlohmann::json::array();
  char name[64];
  for (const auto& info : part.patches()) {
    ooc::throw_if_interrupted();
    const ooc::partition::Patch p = part.load_patch(info.id);
    std::snprintf(name, sizeof name, "patch_%06u.ply", info.id);
    ooc::PlyWriteOptions wo;
    wo.comments = {"ooc partition patch " + std::to_string(info.id)};
    ooc::PlyWriter w(dir + "/" + name, p.positions.size(), p.triangles.size(), wo);
    w.write_vertices({reinterpret_cast<const float*>(p.positions.data()), 3 * p.positions.size()});
    w.write_triangles({reinterpret_cast<const uint32_t*>(p.triangles.data()), 3 * p.triangles.size()});
    w.commit();
    nlohmann::json seams = nlohmann::json::array();
    for (uint32_t s : info.seams) {
      const auto& seam = part.seams()[s];
      seams.push_back({{"id", seam.id},
                       {"other_patch", seam.patches[0] == info.id ? seam.patches[1] : seam.patches[0]},
                       {"closed", seam.closed},
                       {"vertices", seam.vertices}});
    }
    manifest["patches"].push_back({{"id", info.id},
                                   {"file", name},
                                   {"faces", info.faces},
                                   {"vertices", info.vertices},
                                   {"components", info.components},
                                   {"boundary_edges", info.boundary_edges},
                                   {"bbox", {{"min", {info.box.lo.x, info.box.lo.y, info.box.lo.z}},
                                             {"max", {info.box.hi.x, info.box.hi.y, info.box.hi.z}}}},
                                   {"tree_node", info.tree_node},
                                   {"seams", seams}});
  }
  nlohmann::json tree = nlohmann::json::array();
  for (const auto& n : part.tree())
    tree.push_back({{"parent", n.parent}, {"children", n.children}, {"patches", n.patches},
                    {"bbox", {{"min", {n.box.lo.x, n.box.lo.y, n.box.lo.z}}, {"max", {n.box.hi.x, n.box.hi.y, n.box.hi.z}}}}});
  manifest["tree"] = tree;
  const std::string text = manifest.dump(1);
  ooc::write_file_atomically(dir + "/manifest.json", text.data(), text.size());
}

std::string summary(const Partition& part, uint32_t patch_faces, double seconds) {
  const auto& st = part.stats();
  const auto& patches = part.patches();
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(2);
  o << "partition: " << patches.size() << " patches, " << part.seams().size() << " seams, " << st.buckets
    << " buckets, " << st.passes << " passes over the input\n";
  o << "input: " << st.input_vertices << " vertices, " << st.input_triangles << " triangles\n";
  o << "kept: " << st.kept_triangles << " triangles; dropped: " << st.dropped_repeated_index << " with a repeated index, "
    << st.dropped_degenerate_after_weld << " degenerate after welding, " << st.dropped_duplicate << " duplicates";
  if (st.input_short_faces) o << ", " << st.input_short_faces << " faces with fewer than 3 vertices (by the reader)";
  if (st.input_strip_degenerates) o << ", " << st.input_strip_degenerates << " degenerate strip triangles (by the reader)";
  o << "\n";
  o << "vertices: " << st.welded_vertices << " welded, " << st.unreferenced_vertices << " unreferenced\n";
  uint64_t min_faces = UINT64_MAX, max_faces = 0, multi = 0;
  for (const auto& p : patches) {
    min_faces = std::min<uint64_t>(min_faces, p.faces);
    max_faces = std::max<uint64_t>(max_faces, p.faces);
    multi += p.components > 1;
  }
  if (patches.empty()) min_faces = 0;
  const double mean = patches.empty() ? 0 : double(st.kept_triangles) / double(patches.size());
  o << "patch faces: min " << min_faces << ", mean " << mean << ", max " << max_faces << " (limit " << patch_faces
    << "); " << multi << " patches of several components\n";
  o << "patch size histogram (tenths of the limit):";
  for (uint64_t h : ooc::partition::patch_size_histogram(patches, patch_faces)) o << " " << h;
  o << "\n";
  o << "boundary edges per face: " << (st.kept_triangles ? double(st.patch_boundary_edges) / double(st.kept_triangles) : 0.0)
    << " (patch boundaries " << st.patch_boundary_edges << ", seam edges " << st.seam_edges << ", input boundary "
    << st.input_boundary_edges << ")\n";
  o << "topology: " << st.corners << " corners, " << st.non_manifold_edges << " non-manifold edges, "
    << st.misoriented_seam_edges << " misoriented seam edges\n";
  o << "io: read " << ooc::format_bytes(st.bytes_read) << ", spilled " << ooc::format_bytes(st.spill_bytes_written)
    << " compressed (" << ooc::format_bytes(st.spill_bytes_raw) << " raw)\n";
  o << "time: " << seconds << " s (sample " << st.seconds_pass1 << ", distribute " << st.seconds_pass2 << ", patches "
    << st.seconds_buckets << ", seams " << st.seconds_seams << "), "
    << (seconds > 0 ? double(st.input_triangles) / seconds / 1e6 : 0.0) << " M faces/s\n";
  o << "memory: peak " << ooc::format_bytes(ooc::peak_rss_bytes()) << " of " << ooc::format_bytes(st.memory_limit)
    << " allowed (planned " << ooc::format_bytes(st.memory_planned) << ")\n";
  return o.str();
}

void print_normal_offsets(const ooc::codec::RemeshSummary& rs) {
  if (rs.normal_placed + rs.normal_carried + rs.normal_restored + rs.normal_rejected > 0)
    ooc::tools::print_normal_offsets_line(rs.normal_placed, rs.normal_carried, rs.normal_restored, rs.normal_rejected);
  if (rs.surface_fitted + rs.surface_held > 0) ooc::tools::print_surface_fit_line(rs.surface_fitted, rs.surface_held);
}

// The remesh's summary lines; `patches` (when not 0) leads the first.
void print_remesh_summary(const ooc::codec::RemeshSummary& rs, size_t patches) {
  std::printf("remesh: ");
  if (patches > 0) std::printf("%zu patches, ", patches);
  std::printf("%u kept as input triangles, %u raw seams (%u patches remeshed again), base edge %.6g, %llu vertices snapped to features "
              "(%llu around them relaxed)\n",
              rs.fallbacks, rs.raw_seams, rs.remeshed_again, rs.base_edge, static_cast<unsigned long long>(rs.snapped),
              static_cast<unsigned long long>(rs.snap_relaxed));
  print_normal_offsets(rs);
  for (const auto& r : rs.fallback_reasons) std::printf("  kept as input: %s\n", r.c_str());
}

void print_code_summary(const ooc::codec::ModelCodeSummary& cs, uint64_t input_vertices, uint64_t input_triangles,
                        double partition_seconds, const std::string& output) {
  const auto& rs = cs.remesh;
  print_remesh_summary(rs, 0);
  std::printf("coding: quality %d, %s quantizer, %s, estimated %.2f dB against the semi-regular surface\n", cs.quality,
              cs.quantizer == ooc::codec::Quantizer::lattice ? "lattice" : "scalar",
              cs.refit == ooc::codec::Refit::closed_loop ? "closed-loop refit" : "open loop", cs.estimated_psnr);
  uint64_t total = 0;
  for (size_t k = 0; k < cs.level_bytes.size(); ++k) {
    total += cs.level_bytes[k];
    const uint64_t v = k < rs.vertices.size() ? rs.vertices[k] : 0;
    std::printf("  level %zu: %llu vertices, %s (%.3f bits per input vertex up to this level)\n", k, static_cast<unsigned long long>(v),
                ooc::format_bytes(cs.level_bytes[k]).c_str(), 8.0 * double(total) / std::max<double>(1.0, double(input_vertices)));
  }
  const double estimated_bpv = cs.estimated_bits / std::max<double>(1.0, double(input_vertices));
  std::printf("container: %s, %llu tiles, %s = %.3f bits per input vertex (%s %.3f)\n", output.c_str(),
              static_cast<unsigned long long>(cs.tiles), ooc::format_bytes(cs.file_bytes).c_str(),
              8.0 * double(cs.file_bytes) / std::max<double>(1.0, double(input_vertices)),
              cs.rate_codings > 0 ? ("quality chosen by " + std::to_string(cs.rate_codings) + (cs.rate_codings == 1 ? " coding" : " codings") + " of the model, counted").c_str()
                              : "estimated",
              estimated_bpv);
  const double seconds = partition_seconds + cs.seconds_pass1 + cs.seconds_pass2;
  std::printf("time: %.2f s (partition %.2f, remesh and analysis %.2f, coding %.2f), %.0f input faces/s; spill %s\n", seconds,
              partition_seconds, cs.seconds_pass1, cs.seconds_pass2, double(input_triangles) / std::max(seconds, 1e-9),
              ooc::format_bytes(cs.spill_bytes).c_str());
  std::printf("memory: peak %s\n", ooc::format_bytes(ooc::peak_rss_bytes()).c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Ingest a mesh of any size into an ooc container: partition, semi-regular remeshing, wavelet coding.", "ooc-build");
  std::string input, output, memory = "2G", tmp, stop_after, dump;
  int threads = 0;
  uint32_t patch_faces = 65536;
  double weld = 0;
  bool quiet = false;
  app.add_option("input", input, "PLY or OBJ mesh")->required();
  app.add_option("-o,--output", output, "Output container (.ooc)");
  app.add_option("--memory", memory, "Resident memory budget")->check(ooc::tools::byte_size_validator())->capture_default_str();
  app.add_option("--threads", threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  auto* patch_faces_option = app.add_option("--patch-faces", patch_faces, "Most faces per patch (with --levels auto and 5 levels: 4x as many, unless given)")->capture_default_str();
  app.add_option("--tmp", tmp, "Directory for temporary files (default: beside the output)");
  app.add_option("--weld-tolerance", weld, "Weld vertices closer than this grid spacing (0: equal positions only)");
  ooc::tools::RemeshFlags remesh;
  remesh.add_to(app);
  double psnr = 0, rate = 0;
  int quality = -1;
  auto* psnr_option = app.add_option("--psnr", psnr, "Target PSNR of the coded surface against the semi-regular one, dB (default 70)")
                          ->check(ooc::tools::finite_range(20.0, 160.0));
  auto* rate_option = app.add_option("--rate", rate, "Target size in bits per input vertex (the whole file)")->check(ooc::tools::finite_range(0.01, 1000.0));
  auto* quality_option = app.add_option("--quality", quality, "A quality index of the grid instead (0 finest ... 192 coarsest)")
                             ->check(CLI::Range(0, ooc::codec::kMaxQuality));
  bool open_loop = false;
  app.add_flag("--open-loop", open_loop,
               "Code the details as the wavelet transform gives them, without the closed-loop refit of the finer levels (for comparisons)");
  std::string quantizer = "scalar";
  app.add_option("--quantizer", quantizer,
                 "How interior details are quantized: scalar (deadzone, per component) or lattice (BCC lattice points, per vertex, where a level codes all three components)")
      ->check(CLI::IsMember({"scalar", "lattice"}))
      ->capture_default_str();
  psnr_option->excludes(rate_option)->excludes(quality_option);
  rate_option->excludes(quality_option);
  app.add_option("--stop-after", stop_after, "Stop after this stage (partition, remesh) and print its summary")
      ->check(CLI::IsMember({"partition", "remesh"}));
  app.add_option("--dump-patches", dump, "With --stop-after partition: write every patch as PLY and a manifest.json here");
  app.add_flag("-q,--quiet", quiet, "Print nothing on success");
  ooc::keep_freed_memory_for_reuse();
  return ooc::tools::run(app, argc, argv, [&] {
    if (stop_after.empty() && output.empty())
      ooc::fail(ooc::ErrorKind::invalid_argument, "-o OUT.ooc is required (or --stop-after partition|remesh)");
    if (psnr == 0 && rate == 0 && quality < 0) psnr = 70;
    // The surface fit costs about a sixth of the build (igea, the 2M sphere) and brings the remesh
    // 2-3 dB nearer the input; below 72 dB the coding error is so much larger that it saves under 1% of
    // the file (at 75 dB: 1-6%, BENCHMARKS.md).
    remesh.resolve_surface_fit(!(psnr > 0 && psnr < kSurfaceFitFromPsnr));
    if (!dump.empty() && stop_after != "partition")
      ooc::fail(ooc::ErrorKind::invalid_argument, "--dump-patches needs --stop-after partition");
    std::unique_ptr<tbb::global_control> limit;
    if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
    ooc::Progress progress(ooc::Progress::detect(quiet));
    ooc::partition::Options options;
    options.memory_bytes = ooc::parse_byte_size(memory, "--memory");
    options.patch_faces = patch_faces;
    options.temp_dir = !tmp.empty() ? tmp : (output.empty() ? std::string(".") : ooc::parent_directory(output));
    options.weld_tolerance = weld;
    options.progress = &progress;
    if (!std::filesystem::is_directory(options.temp_dir))
      ooc::fail(ooc::ErrorKind::io, options.temp_dir + ": the temporary directory does not exist");
    const double t0 = ooc::tools::now_seconds();
    auto chosen = remesh.choose_partition(input, options, patch_faces, patch_faces_option->count() > 0, quiet);
    const std::unique_ptr<Partition> part = std::move(chosen.part);
    patch_faces = chosen.patch_faces;
    const double seconds = ooc::tools::now_seconds() - t0;
    if (!dump.empty()) dump_patches(*part, dump);
    if (!quiet) std::fputs(summary(*part, patch_faces, seconds).c_str(), stdout);
    if (stop_after == "partition") return 0;

    ooc::release_free_memory();
    if (stop_after.empty()) {
      // A surface without area (every triangle's corners collinear) has nothing for the remesher to
      // sample nor for the coder to scale its steps to.
      const uint64_t triangles = part->stats().input_triangles;
      if (!(ooc::codec::model_area(*part) > 0))
        ooc::fail(ooc::ErrorKind::unsupported, input + (triangles == 0 ? std::string(": it has no triangles")
                                                                      : ": the surface has no area (all of its " + std::to_string(triangles) + " triangles are degenerate)") +
                                                   ": there is nothing to remesh and code");
      // Stages 2 and 3: remeshing and coding in the pool, then the container.
      ooc::codec::ModelCodeOptions co;
      co.remesh = remesh.options;
      co.psnr = psnr;
      co.bits_per_vertex = rate;
      co.quality = quality;
      co.quantizer = quantizer == "lattice" ? ooc::codec::Quantizer::lattice : ooc::codec::Quantizer::scalar;
      co.refit = open_loop ? ooc::codec::Refit::open_loop : ooc::codec::Refit::closed_loop;
      co.temp_dir = options.temp_dir;
      co.progress = &progress;
      const ooc::codec::ModelCodeSummary cs = ooc::codec::code_model(*part, co, output);
      if (!quiet) print_code_summary(cs, part->stats().input_vertices, part->stats().input_triangles, seconds, output);
      const double coded_bpv = 8.0 * double(cs.file_bytes) / std::max<double>(1.0, double(part->stats().input_vertices));
      if (rate > 0 && coded_bpv > rate)
        std::fprintf(stderr, "ooc-build: note: --rate %g is below what the coarsest quality takes (%.3f bits per input vertex): %s is coded at it\n",
                     rate, coded_bpv, output.c_str());
      return 0;
    }
    // Stage 2 alone: every patch remeshed semi-regularly, in the pool, one patch per worker in memory.
    const double t1 = ooc::tools::now_seconds();
    progress.stage("remesh", part->patches().size(), "patches");
    const ooc::codec::RemeshSummary rs = ooc::codec::remesh_patches(*part, remesh.options, [&](uint32_t, ooc::codec::PatchRemesh&&) {
      progress.advance(1);
    });
    progress.end_stage();
    const double remesh_seconds = ooc::tools::now_seconds() - t1;
    if (!quiet) {
      print_remesh_summary(rs, part->patches().size());
      for (size_t k = 0; k < rs.vertices.size(); ++k)
        std::printf("  level %zu: %llu vertices, %llu triangles (patches summed)\n", k,
                    static_cast<unsigned long long>(rs.vertices[k]), static_cast<unsigned long long>(rs.triangles[k]));
      std::printf("remesh time: %.2f s, %.0f input faces/s; memory: peak %s\n", remesh_seconds,
                  part->stats().input_triangles / std::max(remesh_seconds, 1e-9), ooc::format_bytes(ooc::peak_rss_bytes()).c_str());
    }
    return 0;
  });
}
