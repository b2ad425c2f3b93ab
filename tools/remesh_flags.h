// The remeshing flags that ooc-build and ooc-remesh share, declared once: --levels (0 to 8 or auto),
// --base-vertices, --vertex-ratio, --adaptive, --snap, --no-normal-offsets and --surface-fit with their checks, and the partition and
// level count they choose together (codec::partition_for_levels).
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

#include "codec/model_remesh.h"
#include "ooc/error.h"
#include "partition/partition.h"
#include "tools/tool_support.h"

namespace ooc::tools {

// The report lines of the normal offsets and the surface fit (ooc-build and ooc-remesh print the same).
inline void print_normal_offsets_line(uint64_t placed, uint64_t carried, uint64_t restored, uint32_t rejected) {
  std::printf("normal offsets: %llu vertices on their normal lines, %llu carried, %llu kept relaxed (collapsed triangles); %u patches kept relaxed (farther from the input)\n",
              static_cast<unsigned long long>(placed), static_cast<unsigned long long>(carried), static_cast<unsigned long long>(restored), rejected);
}
inline void print_surface_fit_line(uint64_t moved, uint64_t held) {
  std::printf("surface fit: %llu vertices moved along their normals (least squares), %llu held at folds\n", static_cast<unsigned long long>(moved),
              static_cast<unsigned long long>(held));
}

struct RemeshFlags {
  static constexpr int kMostLevels = 8;
  std::string levels = "4";
  codec::ModelRemeshOptions options;  // the flags' values; levels filled by choose_partition()
  std::string surface_fit = "auto";   // options.surface_fit: resolve_surface_fit()

  // --surface-fit into options.surface_fit; `when_auto` is the tool's choice for auto.
  void resolve_surface_fit(bool when_auto) { options.surface_fit = surface_fit == "auto" ? when_auto : surface_fit == "on"; }

  void add_to(CLI::App& app) {
    app.add_option("--levels", levels,
                   "Semi-regular 1:4 levels, 0 to 8, or auto (5 for models large enough that a 5-level base still carries the shape: "
                   "smaller files, fewer well-shaped triangles; else 4)")
        ->check(levels_validator(kMostLevels))
        ->capture_default_str();
    app.add_option("--base-vertices", options.base_vertices, "Base mesh vertices for the whole model (default: --vertex-ratio x input / 4^levels)");
    app.add_option("--vertex-ratio", options.vertex_ratio,
                   "The finest level's vertices over the input's, roughly (the base mesh gets ratio x input / 4^levels; fidelity seeds add a few)")
        ->capture_default_str()
        ->check(finite_range(0.01, codec::kMostVertexRatio))
        ->excludes("--base-vertices");
    app.add_option("--adaptive", options.adaptive, "Subdivide only triangles whose regions all weigh at least EPS")->check(finite_range(0.0));
    app.add_option("--snap", options.snap_distance,
                   "Feature snapping: input vertices farther than this many finest edges from the remeshed surface pull a vertex onto them (0: off)")
        ->check(finite_range(0.0, 100.0))
        ->capture_default_str();
    app.add_flag("!--no-normal-offsets", options.normal_offsets,
                 "Keep the relaxed vertices: no sliding of each onto the normal line of its prediction (which makes the coder's tangential details vanish)");
    app.add_option("--surface-fit", surface_fit,
                   "Move the two finest levels along their normals, off the input surface, nearer it in the mean square (on), keep every vertex on "
                   "it (off), or auto: on, except for ooc-build with --psnr below 72 dB, where the coding error dwarfs the remesh's")
        ->check(CLI::IsMember({"auto", "on", "off"}))
        ->capture_default_str();
  }

  // Partitions `input` with `po` (its patch_faces replaced by the size chosen) for the levels asked or,
  // with --levels auto, chosen (say so unless quiet); options.levels gets them.
  codec::ChosenPartition choose_partition(const std::string& input, partition::Options& po, uint32_t patch_faces, bool patch_faces_given,
                                          bool quiet) {
    const int asked = parse_levels(levels, kMostLevels);
    codec::ChosenPartition chosen = codec::partition_for_levels(
        [&](uint32_t faces) {
          po.patch_faces = faces;
          return partition::Partition::build(input, po);
        },
        asked, patch_faces, !patch_faces_given, options);
    options.levels = chosen.levels;
    if (!quiet && asked < 0) std::printf("levels: %d (auto), patches of up to %u faces\n", chosen.levels, chosen.patch_faces);
    const double input_vertices = double(chosen.part->stats().input_vertices), finer = std::pow(4.0, chosen.levels);
    auto whole = [](double x) { return std::to_string(static_cast<unsigned long long>(std::llround(x))); };
    if (options.base_vertices > 0 && double(options.base_vertices) * finer > codec::kMostVertexRatio * input_vertices)
      fail(ErrorKind::invalid_argument, "--base-vertices " + std::to_string(options.base_vertices) + ": with " + std::to_string(chosen.levels) +
                                            " levels the finest level would have about " + whole(double(options.base_vertices) * finer) +
                                            " vertices, over " + whole(codec::kMostVertexRatio) + " times the input's " + whole(input_vertices) +
                                            ": ask for fewer base vertices or levels");
    if (!quiet && options.base_vertices == 0 && options.vertex_ratio / finer > codec::kMostBaseVertexShare)
      std::printf("note: with %d level%s the base mesh is capped at a quarter of the input's vertices (a simplification of it): the finest level "
                  "has about %.2f times the input's vertices, not %g\n",
                  chosen.levels, chosen.levels == 1 ? "" : "s", codec::kMostBaseVertexShare * finer, options.vertex_ratio);
    return chosen;
  }
};

}  // namespace ooc::tools
