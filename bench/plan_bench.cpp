// ooc-bench-plan FILE.ooc [--repeat N] [--closed-form-only]: the host side of a whole-model decode,
// stage by stage. Parses every tile at its finest level once, then times, best of N: the butterfly
// stencils of every tile on one thread (ns per vertex a level adds), in closed form as the decoders
// build them (the split's layout taken as given), in closed form with the layout checked, read off each
// level's split and from vertex fans (the reference construction), alternated; and BatchPlan::build
// over all tiles in the pool, in ooc-extract's batches.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <limits>

#include "codec/model_coder.h"
#include "codec/tile_codec.h"
#include "codec/wavelet.h"
#include "kernels/batch_decoder.h"
#include "ooc/container.h"
#include "ooc/error.h"
#include "tools/tool_support.h"

namespace {
double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
}  // namespace

int main(int argc, char** argv) {
  ooc::tools::prefer_huge_pages(argv);  // malloc tuned as in ooc-extract
  CLI::App app("Time the host side of decoding a container: stencils and the batch plan.", "ooc-bench-plan");
  std::string input;
  int repeat = 3;
  app.add_option("input", input, "Container (.ooc)")->required();
  app.add_option("--repeat", repeat, "Runs of each stage (the best is printed)")->check(CLI::Range(1, 100));
  bool closed_form_only = false;
  app.add_flag("--closed-form-only", closed_form_only, "Time only the decoders' stencils (in closed form, the layout taken as given), not the other ways nor the batch plans");
  return ooc::tools::run(app, argc, argv, [&] {
    const auto container = ooc::Container::open(input);
    const auto params = ooc::codec::container_params(*container);
    const auto n = static_cast<uint32_t>(container->index().tiles.size());
    std::vector<ooc::kernels::TileRequest> requests(n);
    std::vector<ooc::codec::TileLayout> layouts(n);
    uint64_t odd = 0;
    for (uint32_t t = 0; t < n; ++t) {
      requests[t].tile = t;
      requests[t].neighbours = container->index().tiles[t].neighbours;
      requests[t].neighbour_levels.assign(requests[t].neighbours.size(), ooc::codec::kMaxLevels);
      requests[t].bytes = container->read_levels(t, ooc::codec::kMaxLevels);
      std::string why;
      if (!ooc::codec::parse_tile(requests[t].bytes, params, ooc::codec::kMaxLevels, layouts[t], &why, ooc::codec::Positions::none))
        ooc::fail(ooc::ErrorKind::corrupt, input + ": tile " + std::to_string(t) + ": " + why);
      odd += layouts[t].mesh.parents.size() - layouts[t].mesh.level_end[0];
    }
    // The stencils four ways, alternated.
    using Stencils = ooc::codec::ButterflyWavelet::Stencils;
    const Stencils ways[] = {Stencils::closed_form_of_subdivide, Stencils::closed_form, Stencils::from_split, Stencils::from_fans};
    constexpr int kWays = 4;
    double best[kWays];
    std::fill(best, best + kWays, std::numeric_limits<double>::infinity());
    double best_plan = best[0];
    for (int r = 0; r < repeat; ++r)
      for (int w = 0; w < (closed_form_only ? 1 : kWays); ++w) {
        const double t0 = now();
        size_t terms = 0;
        for (const auto& l : layouts) {
          ooc::codec::ButterflyWavelet wavelet(l.mesh, ooc::codec::ButterflyWavelet::kUpdateWeight, ways[w]);
          for (const auto& level : wavelet.release_tables()) terms += level.term_vertex.size();
        }
        best[w] = std::min(best[w], now() - t0);
        if (terms == 0) std::printf("(no stencil terms)\n");
      }
    // In batches of about 2^22 output triangles, as ooc-extract decodes.
    for (int r = 0; r < (closed_form_only ? 0 : repeat); ++r) {
      const double t0 = now();
      for (uint32_t first = 0; first < n;) {
        uint32_t last = first;
        uint64_t triangles = 0;
        while (last < n && (last == first || triangles < (uint64_t{1} << 22))) triangles += layouts[last++].mesh.faces.back().size();
        const std::vector<ooc::kernels::TileRequest> batch(requests.begin() + first, requests.begin() + last);
        const auto plan = ooc::kernels::BatchPlan::build(batch, params, input);
        first = last;
      }
      best_plan = std::min(best_plan, now() - t0);
    }
    std::printf("tiles %u, vertices added by the levels %llu\n", n, static_cast<unsigned long long>(odd));
    const char* names[] = {"in closed form, the split's layout taken as given (the decoders')", "in closed form", "from the split", "from fans"};
    for (int w = 0; w < (closed_form_only ? 1 : kWays); ++w)
      std::printf("stencils %s (one thread): %.3f s, %.1f ns per added vertex\n", names[w], best[w], 1e9 * best[w] / double(odd));
    if (!closed_form_only) std::printf("batch plans (pool): %.3f s\n", best_plan);
    return 0;
  });
}
