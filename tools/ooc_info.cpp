// ooc-info: counts, bounding box, boundary and non-manifold edges, components of a PLY or OBJ mesh;
// for an ooc container (told by its magic), its version, sizes, tiles and levels, and with --verify
// the checksum of every page.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>

#include "ooc/container.h"
#include "ooc/error.h"
#include "ooc/memory.h"
#include "ooc/mesh_stats.h"
#include "tools/tool_support.h"

namespace {

// What a container holds, from its header and index (every tile block is read and verified); with
// `verify`, every tile's whole stream is read too, which verifies every page.
void container_info(const std::string& path, bool json, bool verify) {
  const auto container = ooc::Container::open(path);
  const ooc::ContainerIndex& index = container->index();
  const auto& tiles = index.tiles;
  int levels = 0;
  for (const auto& t : tiles) levels = std::max(levels, t.levels());
  // Per level k: the bytes of the tiles' level-k segments, and the whole model shown at level k (a
  // tile with fewer levels shows its finest): triangles and the largest error left.
  std::vector<uint64_t> level_bytes(static_cast<size_t>(levels) + 1, 0), level_triangles(level_bytes.size(), 0);
  std::vector<double> level_error(level_bytes.size(), 0.0);
  std::vector<uint64_t> tiles_with_levels(level_bytes.size(), 0);
  for (const auto& t : tiles) {
    if (t.levels() < 0) continue;
    ++tiles_with_levels[static_cast<size_t>(t.levels())];
    for (int k = 0; k <= levels; ++k) {
      const auto kk = static_cast<size_t>(k);
      const auto shown = static_cast<size_t>(std::min(k, t.levels()));
      if (k <= t.levels()) level_bytes[kk] += t.level_end[kk] - (k == 0 ? 0 : t.level_end[kk - 1]);
      level_triangles[kk] += t.level_triangles[shown];
      level_error[kk] = std::max(level_error[kk], static_cast<double>(t.level_error[shown]));
    }
  }
  uint64_t pages_verified = 0;
  if (verify) {
    for (uint32_t t = 0; t < tiles.size(); ++t) {
      ooc::throw_if_interrupted();
      container->read_levels(t, tiles[t].levels());
    }
    pages_verified = container->page_count();
  }
  const double bits_per_vertex = index.input_vertices ? 8.0 * double(container->file_bytes()) / double(index.input_vertices) : 0.0;
  if (json) {
    nlohmann::json j;
    j["file"] = path;
    j["format"] = "ooc container";
    j["version"] = std::to_string(container->major_version()) + "." + std::to_string(container->minor_version());
    j["file_bytes"] = container->file_bytes();
    j["tile_data_bytes"] = container->data_bytes();
    j["pages"] = container->page_count();
    j["page_bytes"] = ooc::kPageBytes;
    j["input_vertices"] = index.input_vertices;
    j["input_faces"] = index.input_triangles;
    j["bits_per_input_vertex"] = bits_per_vertex;
    j["bbox"] = {{"min", {index.box.lo.x, index.box.lo.y, index.box.lo.z}}, {"max", {index.box.hi.x, index.box.hi.y, index.box.hi.z}}};
    j["bbox_diagonal"] = index.box.diagonal();
    j["lattice_step"] = index.lattice_step;
    j["tiles"] = tiles.size();
    j["tree_nodes"] = index.tree.size();
    j["tiles_by_levels"] = tiles_with_levels;
    j["level_bytes"] = level_bytes;
    j["level_triangles"] = level_triangles;
    j["level_error"] = level_error;
    if (verify) j["pages_verified"] = pages_verified;
    std::puts(j.dump(2).c_str());
    return;
  }
  std::printf("file: %s\n", path.c_str());
  std::printf("format: ooc container %d.%d\n", container->major_version(), container->minor_version());
  std::printf("file bytes: %llu (%.3f bits per input vertex)\n", static_cast<unsigned long long>(container->file_bytes()), bits_per_vertex);
  std::printf("tile data: %llu bytes in %llu pages of %u bytes; header, index and tile entries: %llu bytes\n",
              static_cast<unsigned long long>(container->data_bytes()), static_cast<unsigned long long>(container->page_count()),
              ooc::kPageBytes, static_cast<unsigned long long>(container->file_bytes() - container->data_bytes()));
  std::printf("input: %llu vertices, %llu faces\n", static_cast<unsigned long long>(index.input_vertices),
              static_cast<unsigned long long>(index.input_triangles));
  std::printf("bounding box: [%.9g, %.9g, %.9g] - [%.9g, %.9g, %.9g]\n", index.box.lo.x, index.box.lo.y, index.box.lo.z, index.box.hi.x,
              index.box.hi.y, index.box.hi.z);
  std::printf("bounding box diagonal: %.9g\n", index.box.diagonal());
  std::printf("lattice step: %.9g\n", index.lattice_step);
  std::printf("tiles: %zu in a tree of %zu nodes; by their levels:", tiles.size(), index.tree.size());
  for (size_t k = 0; k < tiles_with_levels.size(); ++k)
    if (tiles_with_levels[k]) std::printf(" %zu:%llu", k, static_cast<unsigned long long>(tiles_with_levels[k]));
  std::printf("\n");
  for (size_t k = 0; k < level_bytes.size(); ++k)
    std::printf("level %zu: %llu bytes (%.1f%% of the tile data); the model at this level: %llu triangles, error up to %.3g\n", k,
                static_cast<unsigned long long>(level_bytes[k]),
                container->data_bytes() ? 100.0 * double(level_bytes[k]) / double(container->data_bytes()) : 0.0,
                static_cast<unsigned long long>(level_triangles[k]), level_error[k]);
  if (verify) std::printf("pages verified: %llu of %llu\n", static_cast<unsigned long long>(pages_verified), static_cast<unsigned long long>(container->page_count()));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Print the counts, bounding box, boundary, manifoldness and components of a mesh, or what an ooc container holds.", "ooc-info");
  std::string input, memory = "2G", tmp;
  bool json = false;
  bool verify = false;
  app.add_option("input", input, "PLY or OBJ file, or an ooc container")->required();
  app.add_flag("--verify", verify, "Container: read every page and check its checksum");
  app.add_option("--memory", memory, "Memory for the edge analysis before it spills to --tmp")
      ->check(ooc::tools::byte_size_validator())
      ->capture_default_str();
  app.add_option("--tmp", tmp, "Directory for spilled data (default $TMPDIR or /tmp)");
  app.add_flag("--json", json, "Print JSON instead of text");
  return ooc::tools::run(app, argc, argv, [&] {
    if (ooc::is_container_file(input)) {
      container_info(input, json, verify);
      return 0;
    }
    if (verify) ooc::fail(ooc::ErrorKind::invalid_argument, "--verify: " + input + " is not an ooc container");
    ooc::MeshStatsOptions options;
    options.memory_bytes = ooc::parse_byte_size(memory, "--memory");
    options.temp_dir = tmp;
    const ooc::MeshStatistics s = ooc::compute_mesh_statistics(input, options);
    if (!json) {
      std::fputs(ooc::format_mesh_statistics(s).c_str(), stdout);
      return 0;
    }
    nlohmann::json j;
    j["file"] = s.header.path;
    j["format"] = ooc::to_string(s.header.format);
    j["vertices"] = s.vertices;
    j["faces"] = s.triangles;
    j["bbox"] = {{"min", {s.box.lo.x, s.box.lo.y, s.box.lo.z}}, {"max", {s.box.hi.x, s.box.hi.y, s.box.hi.z}}};
    j["bbox_diagonal"] = s.box.diagonal();
    j["edges"] = s.edges;
    j["boundary_edges"] = s.boundary_edges;
    j["boundary_loops"] = s.boundary_loops == ooc::kUnknownCount ? nlohmann::json() : nlohmann::json(s.boundary_loops);
    j["non_manifold_edges"] = s.non_manifold_edges;
    j["non_manifold_vertices"] = s.non_manifold_vertices;
    j["misoriented_edges"] = s.misoriented_edges;
    j["components"] = s.components;
    j["unreferenced_vertices"] = s.unreferenced_vertices;
    j["degenerate_faces"] = s.degenerate_triangles;
    j["zero_area_faces"] = s.zero_area_triangles;
    j["duplicate_faces"] = s.duplicate_triangles;
    j["duplicate_positions"] =
        s.duplicate_positions == ooc::kUnknownCount ? nlohmann::json() : nlohmann::json(s.duplicate_positions);
    j["euler_characteristic"] = s.euler_characteristic();
    j["valence_histogram"] = s.valence_histogram;
    j["dropped_short_faces"] = s.read.short_faces;
    j["polygons_fanned"] = s.read.polygons_fanned;
    std::puts(j.dump(2).c_str());
    return 0;
  });
}
