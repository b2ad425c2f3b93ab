// ooc-compare: symmetric surface distance (RMS and Hausdorff, one-sided both ways) and PSNR of two meshes.
#include <tbb/global_control.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <memory>

#include "ooc/error.h"
#include "ooc/surface_distance.h"
#include "tools/tool_support.h"

namespace {

ooc::TriangleMesh load_surface(const std::string& path) {
  ooc::TriangleMesh mesh = ooc::load_mesh(path);
  if (mesh.triangles.empty())
    ooc::fail(ooc::ErrorKind::unsupported, path + ": no triangles (" + std::to_string(mesh.positions.size()) +
                                               " vertices): a surface distance needs faces");
  if (!(ooc::surface_area(mesh) > 0))
    ooc::fail(ooc::ErrorKind::unsupported, path + ": zero surface area (every triangle is degenerate)");
  return mesh;
}

std::string decibels(double psnr) {
  if (std::isinf(psnr)) return "inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f dB", psnr);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Symmetric surface distance of two meshes: one-sided and symmetric RMS and Hausdorff distances by "
               "dense sampling of faces, edges and vertices, and PSNR against the bounding-box diagonal of A.",
               "ooc-compare");
  std::string a_path, b_path, samples_text = "1M";
  uint64_t seed = 1;
  int threads = 0;
  bool json = false;
  uint32_t regions = 0;
  app.add_option("a", a_path, "First mesh (PLY or OBJ): its diagonal is the PSNR's peak")->required();
  app.add_option("b", b_path, "Second mesh (PLY or OBJ)")->required();
  app.add_option("--samples", samples_text, "Samples per mesh (1000000, 1M, 2.5e6; 1 to 1e10)")->capture_default_str();
  app.add_option("--seed", seed, "Random seed: the report is a function of the meshes and the options")
      ->capture_default_str();
  app.add_option("--threads", threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  app.add_option("--where", regions,
                 "Also say where each side's squared distances lie: the share of the worst 0.1% and 1% of its "
                 "triangles, and the N places (cells of 1/64 of A's diagonal) that hold the most")
      ->check(CLI::Range(1, 1000));
  app.add_flag("--json", json, "Print JSON instead of text (an infinite PSNR is the string \"inf\")");
  return ooc::tools::run(app, argc, argv, [&] {
    ooc::CompareOptions options;
    options.samples = ooc::tools::parse_count(samples_text, "--samples");
    options.seed = seed;
    options.regions = regions;
    if (options.samples < 1 || options.samples > ooc::kMaxSamples)
      ooc::fail(ooc::ErrorKind::invalid_argument, "--samples: " + samples_text + " is outside [1, 1e10]");
    std::unique_ptr<tbb::global_control> limit;
    if (threads > 0)
      limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);

    const double t0 = ooc::tools::now_seconds();
    const ooc::TriangleMesh a = load_surface(a_path);
    const ooc::TriangleMesh b = load_surface(b_path);
    const double t1 = ooc::tools::now_seconds();
    const ooc::DistanceReport r = ooc::compare_meshes(a, b, options);
    const double t2 = ooc::tools::now_seconds();

    if (json) {
      auto db = [](double v) { return std::isinf(v) ? nlohmann::json("inf") : nlohmann::json(v); };
      nlohmann::json j;
      j["a"] = {{"file", a_path}, {"vertices", a.positions.size()}, {"triangles", a.triangles.size()}, {"samples", r.samples_a}};
      j["b"] = {{"file", b_path}, {"vertices", b.positions.size()}, {"triangles", b.triangles.size()}, {"samples", r.samples_b}};
      j["rms_ab"] = r.rms_ab;
      j["rms_ba"] = r.rms_ba;
      j["rms_sym"] = r.rms_sym;
      j["hausdorff_ab"] = r.hausdorff_ab;
      j["hausdorff_ba"] = r.hausdorff_ba;
      j["hausdorff_sym"] = r.hausdorff_sym;
      j["diagonal_a"] = r.diagonal_a;
      j["psnr_rms_db"] = db(r.psnr_rms);
      j["psnr_hausdorff_db"] = db(r.psnr_hausdorff);
      if (regions > 0) {
        auto where = [](const ooc::ErrorLocalization& w) {
          nlohmann::json places = nlohmann::json::array();
          for (const auto& place : w.regions)
            places.push_back({{"center", {place.center.x, place.center.y, place.center.z}}, {"share", place.share}});
          return nlohmann::json{{"worst_0_1_percent_share", w.worst_0_1}, {"worst_1_percent_share", w.worst_1}, {"regions", places}};
        };
        j["where_ab"] = where(r.where_ab);
        j["where_ba"] = where(r.where_ba);
      }
      j["seed"] = options.seed;
      j["load_seconds"] = t1 - t0;
      j["compare_seconds"] = t2 - t1;
      std::puts(j.dump(2).c_str());
      return 0;
    }
    std::printf("a: %s (%zu vertices, %zu triangles)\n", a_path.c_str(), a.positions.size(), a.triangles.size());
    std::printf("b: %s (%zu vertices, %zu triangles)\n", b_path.c_str(), b.positions.size(), b.triangles.size());
    std::printf("samples a: %llu\n", static_cast<unsigned long long>(r.samples_a));
    std::printf("samples b: %llu\n", static_cast<unsigned long long>(r.samples_b));
    std::printf("rms a->b: %.9g\n", r.rms_ab);
    std::printf("rms b->a: %.9g\n", r.rms_ba);
    std::printf("rms symmetric: %.9g\n", r.rms_sym);
    std::printf("hausdorff a->b: %.9g\n", r.hausdorff_ab);
    std::printf("hausdorff b->a: %.9g\n", r.hausdorff_ba);
    std::printf("hausdorff symmetric: %.9g\n", r.hausdorff_sym);
    std::printf("diagonal a: %.9g\n", r.diagonal_a);
    std::printf("psnr rms: %s\n", decibels(r.psnr_rms).c_str());
    std::printf("psnr hausdorff: %s\n", decibels(r.psnr_hausdorff).c_str());
    if (regions > 0)
      for (const auto& [name, w] : {std::pair{"a->b", &r.where_ab}, std::pair{"b->a", &r.where_ba}}) {
        std::printf("where %s: the worst 0.1%% of triangles hold %.1f%% of the squared distance, the worst 1%% %.1f%%\n", name,
                    100 * w->worst_0_1, 100 * w->worst_1);
        for (const auto& place : w->regions)
          std::printf("  %.1f%% around (%.6g, %.6g, %.6g)\n", 100 * place.share, place.center.x, place.center.y, place.center.z);
      }
    std::printf("time: %.3f s load, %.3f s compare\n", t1 - t0, t2 - t1);
    return 0;
  });
}
