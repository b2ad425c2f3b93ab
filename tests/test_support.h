// Helpers shared by the tests: the shared mesh folder, temporary directories, running the tools,
// measuring peak memory in a child process.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "ooc/mesh_io.h"

namespace ooc::test {

// An icosahedron subdivided `levels` times (1:4), its vertices on the sphere of the given radius.
TriangleMesh icosphere(int levels, double radius = 1.0);

// The path of ../shared/meshes/<name>. When the folder is missing the calling test is skipped, or
// fails when OOC_REQUIRE_SHARED_MESHES=1. Use through OOC_SHARED_MESH(var, "bunny.ply").
bool shared_mesh(const std::string& name, std::string& path, std::string& why_missing);
bool shared_meshes_required();
std::vector<std::string> shared_mesh_names();  // the .ply files the README lists

#define OOC_SHARED_MESH(var, name)                                      \
  std::string var;                                                      \
  do {                                                                  \
    std::string why_;                                                   \
    if (!::ooc::test::shared_mesh((name), var, why_)) {                 \
      if (::ooc::test::shared_meshes_required()) FAIL() << why_;        \
      GTEST_SKIP() << why_;                                             \
    }                                                                   \
  } while (0)

// A fresh directory under the build's temporary folder, removed when the object dies.
class ScratchDir {
 public:
  ScratchDir();
  ~ScratchDir();
  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string tool_path(const std::string& name);  // build/tools/<name>
// Writes `dir`/sphere.ply, the default procedural sphere with `faces` faces, and returns its path.
std::string synthetic_sphere(const ScratchDir& dir, uint64_t faces);
// A command line prefix for programs that run OpenCL (PoCL's threads): in sanitizer builds it turns
// LeakSanitizer off for them, whose exit-time scan crashes now and then in such processes ("Tracer
// caught signal 11"); ASan and UBSan stay on. Empty otherwise.
std::string opencl_env();

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};
// Runs a shell command line, capturing its output.
CommandResult run_command(const std::string& command_line);

// Runs fn in a forked child and returns the child's peak resident set size in bytes (fn's failures
// become test failures through the exit status).
uint64_t child_peak_rss(const std::function<void()>& fn);

// Runs a shell command line with posix_spawn (no copy of this process's memory) and returns its
// result and the peak resident set size of the command (sh counts too, but is tiny).
CommandResult run_measured(const std::string& command_line, uint64_t& peak_rss_bytes);

std::string read_text(const std::string& path);
void write_bytes(const std::string& path, const std::string& bytes);
bool file_exists(const std::string& path);
std::vector<std::string> list_dir(const std::string& path);

// A MeshSink that collects everything (for small inputs).
struct CollectingSink final : MeshSink {
  MeshHeader header;
  std::vector<float> xyz;
  std::vector<uint32_t> indices;
  uint64_t next_vertex = 0;
  bool triangles_before_vertices_ok = false;
  void on_header(const MeshHeader& h) override { header = h; }
  void on_vertices(uint64_t first, std::span<const float> v) override;
  void on_triangles(std::span<const uint32_t> idx) override { indices.insert(indices.end(), idx.begin(), idx.end()); }
};

// Reads bytes held in memory as a mesh named `name` (PLY or OBJ by content).
TriangleMesh parse_mesh(const std::string& bytes, const std::string& name = "test.ply", MeshReadStats* stats = nullptr);

}  // namespace ooc::test
