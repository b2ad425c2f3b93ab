#include "tests/test_support.h"

#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "ooc/error.h"
#include "ooc/io.h"
#include "ooc/synth.h"

extern char** environ;

namespace ooc::test {

TriangleMesh icosphere(int levels, double radius) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  std::vector<Vec3d> p = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                          {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (Vec3d& q : p) q = normalized(q);
  std::vector<Triangle> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                             {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                             {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
    auto midpoint = [&](uint32_t a, uint32_t b) {
      const auto key = std::minmax(a, b);
      auto [it, fresh] = mid.try_emplace(key, static_cast<uint32_t>(p.size()));
      if (fresh) p.push_back(normalized(p[a] + p[b]));
      return it->second;
    };
    std::vector<Triangle> next;
    for (const Triangle& tri : f) {
      const uint32_t ab = midpoint(tri[0], tri[1]), bc = midpoint(tri[1], tri[2]), ca = midpoint(tri[2], tri[0]);
      next.push_back({tri[0], ab, ca});
      next.push_back({tri[1], bc, ab});
      next.push_back({tri[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    f = std::move(next);
  }
  TriangleMesh m;
  for (const Vec3d& q : p) m.positions.push_back(Vec3f(q * radius));
  m.triangles = f;
  return m;
}

namespace fs = std::filesystem;

static std::string shared_dir() {
  if (const char* env = std::getenv("OOC_SHARED_DIR"); env && *env) return env;
  return OOC_SHARED_DIR;
}

bool shared_meshes_required() {
  const char* env = std::getenv("OOC_REQUIRE_SHARED_MESHES");
  return env && std::string(env) == "1";
}

bool shared_mesh(const std::string& name, std::string& path, std::string& why_missing) {
  path = shared_dir() + "/meshes/" + name;
  if (fs::exists(path)) return true;
  why_missing = "shared mesh missing: " + path + " (set OOC_SHARED_DIR; OOC_REQUIRE_SHARED_MESHES=1 makes this fail)";
  return false;
}

std::vector<std::string> shared_mesh_names() {
  return {"bunny.ply", "armadillo_86k.ply", "horse.ply", "igea.ply", "laurana_50k.ply"};
}

ScratchDir::ScratchDir() {
  const fs::path base = fs::temp_directory_path() / "ooc-tests";
  fs::create_directories(base);
  std::string pattern = (base / "t-XXXXXX").string();
  std::vector<char> buf(pattern.begin(), pattern.end());
  buf.push_back('\0');
  if (!::mkdtemp(buf.data())) throw std::runtime_error("mkdtemp failed");
  path_ = buf.data();
}

ScratchDir::~ScratchDir() {
  if (const char* keep = std::getenv("OOC_KEEP_SCRATCH"); keep && *keep == '1') {
    std::fprintf(stderr, "kept scratch directory %s\n", path_.c_str());
    return;
  }
  std::error_code ec;
  fs::remove_all(path_, ec);
}

std::string tool_path(const std::string& name) { return std::string(OOC_TOOLS_DIR) + "/" + name; }

std::string synthetic_sphere(const ScratchDir& dir, uint64_t faces) {
  SynthOptions so;
  so.faces = faces;
  const std::string path = dir.file("sphere.ply");
  write_synthetic_ply(path, so, false);
  return path;
}

std::string opencl_env() {
#ifdef OOC_SANITIZED
  return "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 ";
#else
  return "";
#endif
}

CommandResult run_command(const std::string& command_line) {
  CommandResult r;
  const std::string cmd = command_line + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

uint64_t child_peak_rss(const std::function<void()>& fn) {
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    int code = 0;
    try {
      fn();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "child failed: %s\n", e.what());
      code = 3;
    }
    std::_Exit(code);
  }
  int status = 0;
  struct rusage ru {};
  ::wait4(pid, &status, 0, &ru);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "child process failed";
  return static_cast<uint64_t>(ru.ru_maxrss) * 1024;
}

CommandResult run_measured(const std::string& command_line, uint64_t& peak_rss_bytes) {
  ScratchDir out_dir;
  const std::string out = out_dir.file("output.txt");
  const std::string cmd = command_line + " > " + out + " 2>&1";
  const char* argv[] = {"sh", "-c", cmd.c_str(), nullptr};
  pid_t pid = 0;
  CommandResult r;
  if (::posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char* const*>(argv), environ) != 0) return r;
  int status = 0;
  struct rusage ru {};
  ::wait4(pid, &status, 0, &ru);
  peak_rss_bytes = static_cast<uint64_t>(ru.ru_maxrss) * 1024;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.output = read_text(out);
  return r;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

bool file_exists(const std::string& path) { return fs::exists(path); }

std::vector<std::string> list_dir(const std::string& path) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(path)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

void CollectingSink::on_vertices(uint64_t first, std::span<const float> v) {
  EXPECT_EQ(first, next_vertex) << "vertex chunks out of order";
  next_vertex = first + v.size() / 3;
  xyz.insert(xyz.end(), v.begin(), v.end());
}

TriangleMesh parse_mesh(const std::string& bytes, const std::string& name, MeshReadStats* stats) {
  MemorySource source(name, bytes.data(), bytes.size());
  return load_mesh(source, stats);
}

}  // namespace ooc::test
