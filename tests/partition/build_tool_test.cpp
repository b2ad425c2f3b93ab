// ooc-build --stop-after partition as a program: memory bound, summary, dumps, errors, interruption.
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "ooc/memory.h"
#include "ooc/synth.h"
#include "tests/test_support.h"

namespace ooc::test {
namespace {

std::string build_cmd() { return tool_path("ooc-build"); }

TEST(BuildTool, PeakMemoryStaysWithinASmallBudget) {
#ifdef OOC_SANITIZED
  GTEST_SKIP() << "sanitizers inflate memory; the release build checks the bound";
#endif
  ScratchDir dir;
  SynthOptions so;
  so.faces = 3'000'000;
  so.holes = 4;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  uint64_t peak = 0;
  const auto r = run_measured(build_cmd() + " " + dir.file("m.ply") + " --stop-after partition --memory 96M --patch-faces 4096 -o " +
                                  dir.file("m.ooc"),
                              peak);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_LE(peak, 96ull << 20) << "peak RSS " << format_bytes(peak) << "\n" << r.output;
  EXPECT_NE(r.output.find("buckets"), std::string::npos);
  // Several buckets were needed.
  const auto at = r.output.find(" buckets");
  ASSERT_NE(at, std::string::npos);
  const auto start = r.output.rfind(' ', at - 1);
  EXPECT_GE(std::stoi(r.output.substr(start + 1, at - start - 1)), 2) << r.output;
  EXPECT_EQ(list_dir(dir.path()), std::vector<std::string>{"m.ply"}) << "temporaries left, or an output written";
}

TEST(BuildTool, DumpWritesEveryPatchAndAManifest) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 40000;
  so.shape = SynthShape::torus;
  write_synthetic_ply(dir.file("t.ply"), so, false);
  const auto r = run_command(build_cmd() + " " + dir.file("t.ply") + " --stop-after partition --patch-faces 3000 -q --dump-patches " +
                             dir.file("dump"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(r.output.empty()) << "--quiet printed: " << r.output;
  const auto manifest = nlohmann::json::parse(read_text(dir.file("dump/manifest.json")));
  uint64_t faces = 0;
  for (const auto& p : manifest["patches"]) {
    const TriangleMesh m = load_mesh(dir.file("dump/" + p["file"].get<std::string>()));
    EXPECT_EQ(m.triangles.size(), p["faces"].get<size_t>());
    faces += m.triangles.size();
    for (const auto& s : p["seams"]) EXPECT_GE(s["vertices"].size(), 2u);
    EXPECT_EQ(p["bbox"]["min"].size(), 3u);
  }
  EXPECT_EQ(faces, 40000u);
  EXPECT_FALSE(manifest["tree"].empty());
}

// ooc-info on what ooc-build wrote: the container's sizes and levels add up, --verify reads every page,
// and a flipped byte in the tile data is found by --verify (the index alone does not cover it).
TEST(BuildTool, InfoSummarizesAndVerifiesAContainer) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 30000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  auto r = run_command(build_cmd() + " " + dir.file("m.ply") + " -o " + dir.file("m.ooc") + " --patch-faces 4000 -q");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string info = tool_path("ooc-info");
  r = run_command(info + " --json " + dir.file("m.ooc"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["format"], "ooc container");
  EXPECT_EQ(j["file_bytes"].get<uint64_t>(), read_text(dir.file("m.ooc")).size());
  EXPECT_EQ(j["input_faces"].get<uint64_t>(), 30000u);
  EXPECT_GE(j["tiles"].get<uint64_t>(), 4u);
  uint64_t level_bytes = 0;
  for (const auto& b : j["level_bytes"]) level_bytes += b.get<uint64_t>();
  EXPECT_EQ(level_bytes, j["tile_data_bytes"].get<uint64_t>());
  const auto& triangles = j["level_triangles"];
  ASSERT_GE(triangles.size(), 2u);
  for (size_t k = 1; k < triangles.size(); ++k) EXPECT_EQ(triangles[k].get<uint64_t>(), 4 * triangles[k - 1].get<uint64_t>()) << "level " << k;
  EXPECT_EQ(j["level_error"].back().get<double>(), 0.0);
  r = run_command(info + " --verify " + dir.file("m.ooc"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("format: ooc container 11."), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("pages verified: " + std::to_string(j["pages"].get<uint64_t>()) + " of "), std::string::npos) << r.output;
  // One byte of the tile data (it starts after the 168-byte header) flipped.
  std::string bytes = read_text(dir.file("m.ooc"));
  bytes[200] = static_cast<char>(bytes[200] ^ 0x10);
  write_bytes(dir.file("flipped.ooc"), bytes);
  r = run_command(info + " " + dir.file("flipped.ooc"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = run_command(info + " --verify " + dir.file("flipped.ooc"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("page 0"), std::string::npos) << r.output;
  // Truncated inside the header, and a file with the magic but nothing after it.
  write_bytes(dir.file("short.ooc"), bytes.substr(0, 100));
  r = run_command(info + " " + dir.file("short.ooc"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("short.ooc: truncated inside the header"), std::string::npos) << r.output;
  write_bytes(dir.file("magic.ooc"), bytes.substr(0, 8));
  r = run_command(info + " --json " + dir.file("magic.ooc"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("magic.ooc: not an ooc container"), std::string::npos) << r.output;
  r = run_command(info + " --verify " + dir.file("m.ply"));
  EXPECT_EQ(r.exit_code, 2) << r.output;  // a usage error
  EXPECT_NE(r.output.find("not an ooc container"), std::string::npos) << r.output;
}

TEST(BuildTool, ErrorsAreClearAndLeaveNothing) {
  ScratchDir dir;
  write_bytes(dir.file("bad.ply"), "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                                   "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                   "0 0 0\n1 1 1\n3 0 1 7\n");
  // Every triangle's corners on one line: no area to remesh or code (it stopped on a coding step out of
  // range, which named neither the file nor the cause).
  std::string line = "ply\nformat ascii 1.0\nelement vertex 40\nproperty float x\nproperty float y\nproperty float z\n"
                     "element face 38\nproperty list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 40; ++i) line += std::to_string(i) + " 0 0\n";
  for (int i = 0; i < 38; ++i) line += "3 " + std::to_string(i) + " " + std::to_string(i + 1) + " " + std::to_string(i + 2) + "\n";
  write_bytes(dir.file("line.ply"), line);
  write_bytes(dir.file("empty.ply"), "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                     "element face 0\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n");
  SynthOptions so;
  so.faces = 20000;
  write_synthetic_ply(dir.file("ok.ply"), so, false);
  struct Case {
    std::string args, expect;
    int code;
  };
  const std::vector<Case> cases = {
      {dir.file("line.ply") + " -o " + dir.file("x.ooc"), "line.ply: the surface has no area (all of its 38 triangles are degenerate)", 1},
      {dir.file("empty.ply") + " -o " + dir.file("x.ooc"), "empty.ply: it has no triangles: there is nothing to remesh and code", 1},
      {dir.file("bad.ply") + " --stop-after partition", "bad.ply: element 'face' record 0 (line 12): vertex index 7 out of range", 1},
      {dir.file("none.ply") + " --stop-after partition", "none.ply", 1},
      {dir.file("ok.ply"), "-o OUT.ooc is required", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --adaptive 0.5", "cannot be coded yet", 1},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --psnr 70 --rate 2", "excludes", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --psnr 1000", "--psnr", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --vertex-ratio 1000", "--vertex-ratio", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --vertex-ratio nan", "--vertex-ratio", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --vertex-ratio 3 --base-vertices 100", "excludes", 2},
      // 100000 base vertices refined 4 times: 25.6M finest vertices for 10k input ones (it ran past --memory).
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --base-vertices 100000", "--base-vertices 100000: with 4 levels the finest level would have about 25600000 vertices", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --quantizer vector", "--quantizer", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --open-loop=maybe", "--open-loop", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --levels 9", "--levels: '9' is neither auto nor a whole number from 0 to 8", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --levels -1", "--levels", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --levels automatic", "--levels: 'automatic' is neither", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --snap -1", "--snap", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --snap nan", "--snap", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --no-normal-offsets=maybe", "--no-normal-offsets", 2},
      {dir.file("ok.ply") + " -o " + dir.file("x.ooc") + " --surface-fit maybe", "--surface-fit", 2},
      {dir.file("ok.ply") + " --stop-after partition --memory 8M", "too small", 1},
      {dir.file("ok.ply") + " --stop-after partition --memory lots", "--memory", 2},
      {dir.file("ok.ply") + " --stop-after partition --patch-faces 2", "--patch-faces", 2},
      {dir.file("ok.ply") + " --stop-after partition --tmp " + dir.file("nowhere"), "nowhere", 1},
      {dir.file("ok.ply") + " --stop-after code", "--stop-after", 2},
  };
  for (const Case& c : cases) {
    const auto r = run_command(build_cmd() + " " + c.args);
    EXPECT_EQ(r.exit_code, c.code) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.expect), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find("error"), std::string::npos) << r.output;
  }
  EXPECT_EQ(list_dir(dir.path()), (std::vector<std::string>{"bad.ply", "empty.ply", "line.ply", "ok.ply"}));
}

// A --rate below what the coarsest quality takes still gives a file, coded at the coarsest, and says so;
// one it fits says nothing of the kind and lands under it.
TEST(BuildTool, RateBelowTheCoarsestQualityIsNamed) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 20000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const auto low = run_command(build_cmd() + " " + dir.file("m.ply") + " -o " + dir.file("low.ooc") + " --rate 0.01");
  ASSERT_EQ(low.exit_code, 0) << low.output;
  EXPECT_NE(low.output.find("--rate 0.01 is below what the coarsest quality takes"), std::string::npos) << low.output;
  EXPECT_TRUE(std::filesystem::exists(dir.file("low.ooc")));
  const auto fits = run_command(build_cmd() + " " + dir.file("m.ply") + " -o " + dir.file("fits.ooc") + " --rate 2");
  ASSERT_EQ(fits.exit_code, 0) << fits.output;
  EXPECT_EQ(fits.output.find("below what the coarsest"), std::string::npos) << fits.output;
  EXPECT_NE(fits.output.find("codings of the model, counted"), std::string::npos) << fits.output;
  EXPECT_LE(std::filesystem::file_size(dir.file("fits.ooc")) * 8.0, 2.0 * 10002) << "the sphere's 10,002 vertices";
}

// --levels auto names its choice; a small model keeps four levels (Remesh.AutomaticLevels* has the rule).
TEST(BuildTool, LevelsAutoNamesItsChoice) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 20000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const auto r = run_command(build_cmd() + " " + dir.file("m.ply") + " --stop-after remesh --levels auto --patch-faces 8000");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("levels: 4 (auto)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("  level 4: "), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("  level 5: "), std::string::npos) << r.output;
}

// ooc-remesh's report: every level with its error, the features' and normal offsets' counts, and where
// the finest level's error lies; the output is the finest level, a closed surface like the input.
TEST(BuildTool, RemeshReportsEachLevelAndWhereTheErrorLies) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 20000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const auto r = run_command(tool_path("ooc-remesh") + " " + dir.file("m.ply") + " -o " + dir.file("r.ply") +
                             " --levels 3 --patch-faces 8000 --error-samples 100k");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* line : {"level 0: ", "level 1: ", "level 2: ", "level 3: ", "features: ", "normal offsets: ", "surface fit: ",
                           "  input -> remesh: the worst 0.1% of triangles hold ", "  remesh -> input: the worst 0.1% of triangles hold ",
                           "euler 2, components 1"})
    EXPECT_NE(r.output.find(line), std::string::npos) << line << "\n" << r.output;
  EXPECT_EQ(r.output.find("level 4: "), std::string::npos) << r.output;
  const TriangleMesh out = load_mesh(dir.file("r.ply"));
  const std::string level3 = r.output.substr(r.output.find("level 3: "));
  EXPECT_EQ(level3.find("level 3: " + std::to_string(out.positions.size()) + " vertices"), 0u) << level3;
}

TEST(BuildTool, BuildsAContainerThatExtractDecodes) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 20000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const auto build = run_command(build_cmd() + " " + dir.file("m.ply") + " -o " + dir.file("m.ooc") + " --patch-faces 4000 --psnr 60");
  ASSERT_EQ(build.exit_code, 0) << build.output;
  EXPECT_NE(build.output.find("bits per input vertex"), std::string::npos) << build.output;
  const std::string extract = opencl_env() + tool_path("ooc-extract");
  const auto full = run_command(extract + " " + dir.file("m.ooc") + " -o " + dir.file("full.ply"));
  ASSERT_EQ(full.exit_code, 0) << full.output;
  EXPECT_NE(full.output.find("boundary edges 0, non-manifold edges 0, components 1"), std::string::npos) << full.output;
  const auto coarse = run_command(extract + " " + dir.file("m.ooc") + " -o " + dir.file("coarse.ply") + " --level 1");
  ASSERT_EQ(coarse.exit_code, 0) << coarse.output;
  EXPECT_LT(read_text(dir.file("coarse.ply")).size(), read_text(dir.file("full.ply")).size());
  // The OpenCL kernels and the C++ path write the same file; the device is named.
  for (const std::string device : {"opencl", "cpu"}) {
    const auto r = run_command(extract + " " + dir.file("m.ooc") + " -o " + dir.file(device + ".ply") + " --device " + device + " --level 1");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find(device == "cpu" ? "C++ path" : "with OpenCL on"), std::string::npos) << r.output;
  }
  EXPECT_TRUE(read_text(dir.file("opencl.ply")) == read_text(dir.file("cpu.ply")));
  EXPECT_TRUE(read_text(dir.file("cpu.ply")) == read_text(dir.file("coarse.ply")));
  std::remove(dir.file("opencl.ply").c_str());
  std::remove(dir.file("cpu.ply").c_str());
  // A truncated container: a clear error, no output.
  const std::string bytes = read_text(dir.file("m.ooc"));
  write_bytes(dir.file("cut.ooc"), bytes.substr(0, bytes.size() / 2));
  const auto cut = run_command(extract + " " + dir.file("cut.ooc") + " -o " + dir.file("cut.ply"));
  EXPECT_EQ(cut.exit_code, 1) << cut.output;
  EXPECT_NE(cut.output.find("cut.ooc: truncated"), std::string::npos) << cut.output;
  EXPECT_FALSE(file_exists(dir.file("cut.ply")));
  EXPECT_EQ(list_dir(dir.path()), (std::vector<std::string>{"coarse.ply", "cut.ooc", "full.ply", "m.ooc", "m.ply"}));
}

// --open-loop codes the details as the transform gives them (the closed-loop refit is the default): a
// different file of the same model, which decodes to the same mesh connectivity.
TEST(BuildTool, OpenLoopIsAnotherValidCodingOfTheSameModel) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 20000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const std::string extract = opencl_env() + tool_path("ooc-extract");
  std::string decoded[2];
  for (int w = 0; w < 2; ++w) {
    const std::string name = w == 0 ? "closed" : "open";
    const auto build = run_command(build_cmd() + " " + dir.file("m.ply") + " -o " + dir.file(name + ".ooc") + " --patch-faces 4000 --quality 90" +
                                   (w == 1 ? " --open-loop" : ""));
    ASSERT_EQ(build.exit_code, 0) << build.output;
    EXPECT_NE(build.output.find(w == 0 ? "scalar quantizer, closed-loop refit, estimated" : "scalar quantizer, open loop, estimated"), std::string::npos)
        << build.output;
    const auto r = run_command(extract + " " + dir.file(name + ".ooc") + " -o " + dir.file(name + ".ply") + " --device cpu");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    decoded[w] = r.output.substr(r.output.find("output:"));
    decoded[w] = decoded[w].substr(decoded[w].find(','));  // past the file name
  }
  EXPECT_FALSE(read_text(dir.file("closed.ooc")) == read_text(dir.file("open.ooc")));
  EXPECT_EQ(decoded[0].substr(0, decoded[0].find('\n')), decoded[1].substr(0, decoded[1].find('\n')));
}

// --surface-fit auto: off for the default --psnr 70 (the coding error dwarfs the remesh's), on from
// 72 dB and for --quality; on and off override it; the fitted model is another file.
TEST(BuildTool, SurfaceFitRunsForHighTargetsUnlessTold) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 20000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  struct Case {
    const char* flags;
    bool fitted;
  };
  int k = 0;
  for (const Case c : {Case{"", false}, Case{" --psnr 75", true}, Case{" --quality 90", true}, Case{" --surface-fit on", true},
                       Case{" --psnr 75 --surface-fit off", false}}) {
    const std::string out = dir.file("m" + std::to_string(k++) + ".ooc");
    const auto build = run_command(build_cmd() + " " + dir.file("m.ply") + " -o " + out + " --patch-faces 4000" + c.flags);
    ASSERT_EQ(build.exit_code, 0) << c.flags << "\n" << build.output;
    EXPECT_EQ(build.output.find("surface fit: ") != std::string::npos, c.fitted) << c.flags << "\n" << build.output;
  }
  // The default and the same target fitted differ in the remesh, so in the bytes.
  EXPECT_FALSE(read_text(dir.file("m0.ooc")) == read_text(dir.file("m3.ooc")));
}

// ooc-extract plans the next batch while one decodes: one tile per batch gives the same file as one
// batch, and a corrupt page that a later batch reads is still a clear error that leaves no output.
TEST(BuildTool, ExtractDecodesBatchByBatchAndStopsAtACorruptPage) {
  ScratchDir dir;
  const auto build = run_command(build_cmd() + " " + synthetic_sphere(dir, 20000) + " -o " + dir.file("m.ooc") + " --patch-faces 4000 --quiet");
  ASSERT_EQ(build.exit_code, 0) << build.output;
  const std::string extract = opencl_env() + tool_path("ooc-extract");
  for (const std::string device : {"opencl", "cpu"}) {
    const auto whole = run_command(extract + " " + dir.file("m.ooc") + " -o " + dir.file("whole.ply") + " --device " + device);
    ASSERT_EQ(whole.exit_code, 0) << whole.output;
    const auto single = run_command(extract + " " + dir.file("m.ooc") + " -o " + dir.file("single.ply") + " --device " + device + " --batch-triangles 1");
    ASSERT_EQ(single.exit_code, 0) << single.output;
    EXPECT_TRUE(read_text(dir.file("whole.ply")) == read_text(dir.file("single.ply"))) << device;
  }
  // The last byte of the tile data (the finest level's segments: every batch reads some of that page).
  std::string bytes = read_text(dir.file("m.ooc"));
  uint64_t data_offset = 0, data_bytes = 0;
  std::memcpy(&data_offset, bytes.data() + 40, 8);
  std::memcpy(&data_bytes, bytes.data() + 48, 8);
  ASSERT_GT(data_bytes, 0u);
  ASSERT_LE(data_offset + data_bytes, bytes.size());
  const size_t last = data_offset + data_bytes - 1;
  bytes[last] = static_cast<char>(bytes[last] ^ 0x40);
  write_bytes(dir.file("bad.ooc"), bytes);
  for (const std::string batch : {"1", "4194304"}) {
    const auto r = run_command(extract + " " + dir.file("bad.ooc") + " -o " + dir.file("bad.ply") + " --batch-triangles " + batch);
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("bad.ooc"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("page"), std::string::npos) << r.output;
    EXPECT_FALSE(file_exists(dir.file("bad.ply")));
  }
  const auto zero = run_command(extract + " " + dir.file("m.ooc") + " -o " + dir.file("z.ply") + " --batch-triangles 0");
  EXPECT_EQ(zero.exit_code, 2) << zero.output;
  EXPECT_NE(zero.output.find("--batch-triangles"), std::string::npos) << zero.output;
  EXPECT_EQ(list_dir(dir.path()), (std::vector<std::string>{"bad.ooc", "m.ooc", "single.ply", "sphere.ply", "whole.ply"}));
}

TEST(BuildTool, ExtractAndRemeshRefuseBadInputAndLeaveNothing) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 2000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const auto build = run_command(build_cmd() + " " + dir.file("m.ply") + " -o " + dir.file("m.ooc") + " --quiet");
  ASSERT_EQ(build.exit_code, 0) << build.output;
  const std::string extract = opencl_env() + tool_path("ooc-extract"), remesh = tool_path("ooc-remesh");
  struct Case {
    std::string command, expect;
    int code;
  };
  const std::vector<Case> cases = {
      {extract + " " + dir.file("m.ply") + " -o " + dir.file("out.ply"), "m.ply: not an ooc container", 1},
      {extract + " " + dir.file("none.ooc") + " -o " + dir.file("out.ply"), "none.ooc", 1},
      {extract + " " + dir.file("m.ooc") + " -o " + dir.file("out.ply") + " --bytes-fraction 2", "--bytes-fraction", 2},
      {extract + " " + dir.file("m.ooc") + " -o " + dir.file("out.ply") + " --level 1 --bytes-fraction 0.5", "excludes", 2},
      {extract + " " + dir.file("m.ooc") + " -o " + dir.file("out.ply") + " --level 99", "--level", 2},
      {extract + " " + dir.file("m.ooc") + " -o " + dir.file("out.ply") + " --device gpu", "--device", 2},
      {remesh + " " + dir.file("m.ply") + " -o " + dir.file("out.ply") + " --error-samples 0", "--error-samples", 2},
      {remesh + " " + dir.file("m.ply") + " -o " + dir.file("out.ply") + " --vertex-ratio 0", "--vertex-ratio", 2},
      {remesh + " " + dir.file("m.ply") + " -o " + dir.file("out.ply") + " --levels 9", "--levels: '9' is neither auto nor a whole number from 0 to 8", 2},
      {remesh + " " + dir.file("m.ply") + " -o " + dir.file("out.ply") + " --levels auto5", "--levels: 'auto5' is neither", 2},
      {remesh + " " + dir.file("m.ply") + " -o " + dir.file("out.ply") + " --snap 1000", "--snap", 2},
      {remesh + " " + dir.file("m.ply") + " -o " + dir.file("out.ply") + " --snap inf", "--snap", 2},
      {remesh + " " + dir.file("m.ply") + " -o " + dir.file("out.ply") + " --no-normal-offsets=maybe", "--no-normal-offsets", 2},
      {remesh + " " + dir.file("m.ply") + " -o " + dir.file("out.ply") + " --surface-fit maybe", "--surface-fit", 2},
      {extract + " " + dir.file("m.ooc") + " -o " + dir.file("out.ply") + " --bytes-fraction nan", "--bytes-fraction", 2},
  };
  for (const Case& c : cases) {
    const auto r = run_command(c.command);
    EXPECT_EQ(r.exit_code, c.code) << c.command << "\n" << r.output;
    EXPECT_NE(r.output.find(c.expect), std::string::npos) << c.command << "\n" << r.output;
    EXPECT_NE(r.output.find("error"), std::string::npos) << r.output;
  }
  EXPECT_EQ(list_dir(dir.path()), (std::vector<std::string>{"m.ooc", "m.ply"}));
}

TEST(BuildTool, AFullDiskIsAClearErrorAndLeavesNothing) {
  // A file-size limit makes the spill writes fail the way a full disk does.
  ScratchDir dir;
  SynthOptions so;
  so.faces = 1'000'000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const auto r = run_command("cd " + dir.path() + " && ulimit -f 2048 && " + build_cmd() + " m.ply --stop-after partition --tmp .");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("write failed"), std::string::npos) << r.output;
  EXPECT_EQ(list_dir(dir.path()), std::vector<std::string>{"m.ply"}) << r.output;
}

TEST(BuildTool, InterruptionRemovesTheWorkDirectory) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 6'000'000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  const auto r = run_command("cd " + dir.path() + " && (" + build_cmd() +
                             " m.ply --stop-after partition --tmp . & pid=$!; sleep 0.7; kill -TERM $pid; wait $pid; echo exit=$?)");
  EXPECT_NE(r.output.find("exit=130"), std::string::npos) << r.output;
  EXPECT_EQ(list_dir(dir.path()), std::vector<std::string>{"m.ply"}) << r.output;
}

// Stopped while the patches are remeshed: the remeshers run parallel loops of their own, which a
// cancelled outer loop used to cut short (a half-filled nearest-point table, then a crash).
TEST(BuildTool, InterruptionWhileRemeshingStopsCleanly) {
  ScratchDir dir;
  SynthOptions so;
  so.faces = 1'000'000;
  write_synthetic_ply(dir.file("m.ply"), so, false);
  // Killed once the partition has ended (its last stage, seams, printed), a moment into the remeshing.
  const auto r = run_command("cd " + dir.path() + " && (" + build_cmd() +
                             " m.ply -o m.ooc --tmp . > log 2>&1 & pid=$!; for i in $(seq 1 1200); do grep -q 'seams .*done' log && break; "
                             "sleep 0.05; done; sleep 0.3; kill -TERM $pid; wait $pid; echo exit=$?; cat log)");
  EXPECT_NE(r.output.find("exit=130"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ooc-build: stopped: terminated"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("code 2/2"), std::string::npos) << "the build ended before the signal: " << r.output;
  EXPECT_EQ(list_dir(dir.path()), (std::vector<std::string>{"log", "m.ply"})) << r.output;
}

}  // namespace
}  // namespace ooc::test
