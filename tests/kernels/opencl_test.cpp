#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <vector>

#include "kernels/opencl.h"
#include "ooc/container.h"
#include "ooc/error.h"
#include "ooc/io.h"
#include "tests/test_support.h"

namespace ooc::kernels {
namespace {

TEST(OpenCl, OpensTheDeviceAndPassesTheSelfTest) {
  const auto c = Context::open();
  EXPECT_FALSE(c->info().name.empty());
  EXPECT_GE(c->info().compute_units, 1u);
  const char* cache = std::getenv("POCL_CACHE_DIR");
  ASSERT_NE(cache, nullptr) << "the kernel cache directory is configured";
}

TEST(OpenCl, EmbeddedSourcesAndBuildErrors) {
  EXPECT_NE(kernel_source("selftest.cl").find("__kernel"), std::string_view::npos);
  EXPECT_THROW(kernel_source("nope.cl"), Error);
  const auto c = Context::open();
  try {
    // A valid program built with a bad option: the error carries the build log.
    c->build("selftest.cl", "-DX -cl-this-option-does-not-exist");
    FAIL() << "bad option accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("selftest.cl"), std::string::npos) << e.what();
  }
}

// Runs selftest.cl's kernel from `program`: out[i] = in[i] * 3 + (i ^ 5).
bool selftest_computes(const Context& c, cl_program program) {
  cl_int e = CL_SUCCESS;
  cl_kernel k = clCreateKernel(program, "selftest", &e);
  if (e != CL_SUCCESS) return false;
  constexpr int n = 100;
  std::vector<cl_int> in(n), out(n, 0);
  for (int i = 0; i < n; ++i) in[static_cast<size_t>(i)] = 11 * i - 40;
  cl_mem a = clCreateBuffer(c.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof(cl_int) * n, in.data(), &e);
  cl_mem b = clCreateBuffer(c.context(), CL_MEM_WRITE_ONLY, sizeof(cl_int) * n, nullptr, &e);
  const cl_int count = n;
  clSetKernelArg(k, 0, sizeof a, &a);
  clSetKernelArg(k, 1, sizeof b, &b);
  clSetKernelArg(k, 2, sizeof count, &count);
  const size_t global = 128;
  bool ok = clEnqueueNDRangeKernel(c.queue(), k, 1, nullptr, &global, nullptr, 0, nullptr, nullptr) == CL_SUCCESS &&
            clEnqueueReadBuffer(c.queue(), b, CL_TRUE, 0, sizeof(cl_int) * n, out.data(), 0, nullptr, nullptr) == CL_SUCCESS;
  for (int i = 0; i < n; ++i) ok &= out[static_cast<size_t>(i)] == in[static_cast<size_t>(i)] * 3 + (i ^ 5);
  clReleaseMemObject(a);
  clReleaseMemObject(b);
  clReleaseKernel(k);
  return ok;
}

// A cache file as build() writes it: magic, the XXH3-64 of the payload, a payload.
bool whole_cache_file(const std::string& path) {
  const std::vector<uint8_t> f = read_file(path, uint64_t{1} << 28);
  uint64_t sum = 0;
  if (f.size() <= 16 || std::memcmp(f.data(), "OOCBIN1\n", 8) != 0) return false;
  std::memcpy(&sum, f.data() + 8, 8);
  return checksum64({f.data() + 16, f.size() - 16}) == sum;
}

TEST(OpenCl, ProgramBinariesAreCachedAndADamagedOneIsRebuilt) {
  TempDir dir(std::filesystem::temp_directory_path().string(), "ooc-programs-");
  const char* previous = std::getenv("XDG_CACHE_HOME");
  const std::string saved = previous ? previous : "";
  ::setenv("XDG_CACHE_HOME", dir.path().c_str(), 1);
  const auto c = Context::open();
  const std::string path = c->binary_cache_path(kernel_source("selftest.cl"), "");
  ASSERT_EQ(path.rfind(dir.path() + "/ooc/programs/", 0), 0u) << path;
  EXPECT_NE(c->binary_cache_path(kernel_source("selftest.cl"), "-DX"), path) << "the options are part of the key";
  EXPECT_NE(c->binary_cache_path(kernel_source("decode.cl"), ""), path) << "the source is part of the key";
  ASSERT_TRUE(std::filesystem::exists(path)) << "open() built the self-test, which stores its binary";
  ASSERT_TRUE(whole_cache_file(path));
  const std::vector<uint8_t> stored = read_file(path, uint64_t{1} << 28);

  // From the cache, then from a damaged cache (a flipped byte, a truncation): a working program, and
  // the file is rewritten whole (not byte-identical: PoCL's binary then also holds the work-group
  // functions it compiled when the kernel ran).
  auto build_and_run = [&] {
    cl_program p = c->build("selftest.cl");
    const bool ok = selftest_computes(*c, p);
    clReleaseProgram(p);
    return ok;
  };
  EXPECT_TRUE(build_and_run());
  std::vector<uint8_t> damaged = stored;
  damaged[damaged.size() / 2] ^= 0x40;
  write_file_atomically(path, damaged.data(), damaged.size());
  EXPECT_TRUE(build_and_run());
  EXPECT_TRUE(whole_cache_file(path));
  write_file_atomically(path, stored.data(), 20);
  EXPECT_TRUE(build_and_run());
  EXPECT_TRUE(whole_cache_file(path));
  // A payload that is not a binary at all, with a valid checksum, is refused by the driver and rebuilt.
  std::vector<uint8_t> garbage(stored.begin(), stored.begin() + 16);
  garbage.resize(16 + 1000, 0x5a);
  const uint64_t sum = checksum64({garbage.data() + 16, 1000});
  std::memcpy(garbage.data() + 8, &sum, 8);
  write_file_atomically(path, garbage.data(), garbage.size());
  EXPECT_TRUE(build_and_run());
  EXPECT_TRUE(whole_cache_file(path));

  // The cache is what build() loads: another program's binary under the self-test's key gives a program
  // without the self-test's kernel.
  clReleaseProgram(c->build("decode.cl", "-cl-std=CL1.2"));
  const std::vector<uint8_t> decode = read_file(c->binary_cache_path(kernel_source("decode.cl"), "-cl-std=CL1.2"), uint64_t{1} << 28);
  write_file_atomically(path, decode.data(), decode.size());
  EXPECT_FALSE(build_and_run());
  std::filesystem::remove(path);
  EXPECT_TRUE(build_and_run());

  ::setenv("OOC_PROGRAM_CACHE", "0", 1);
  EXPECT_EQ(c->binary_cache_path(kernel_source("selftest.cl"), ""), "");
  ::unsetenv("OOC_PROGRAM_CACHE");
  if (previous) ::setenv("XDG_CACHE_HOME", saved.c_str(), 1);
  else ::unsetenv("XDG_CACHE_HOME");
}

TEST(OpenCl, DeviceChoice) {
  EXPECT_EQ(parse_device_choice("auto"), DeviceChoice::automatic);
  EXPECT_EQ(parse_device_choice("cpu"), DeviceChoice::cpu);
  EXPECT_EQ(parse_device_choice("opencl"), DeviceChoice::opencl);
  EXPECT_THROW(parse_device_choice("gpu"), Error);
  Selection cpu = select_device(DeviceChoice::cpu);
  EXPECT_EQ(cpu.context, nullptr);
  EXPECT_NE(cpu.note.find("CPU"), std::string::npos);
  Selection any = select_device(DeviceChoice::automatic);
  ASSERT_NE(any.context, nullptr) << any.note;
  EXPECT_NE(any.note.find("OpenCL"), std::string::npos);
}

TEST(OpenCl, AutoFallsBackClearlyWhenNoDeviceWorks) {
  auto broken = []() -> std::unique_ptr<Context> {
    fail(ErrorKind::unsupported, "no OpenCL platform is installed (test)");
  };
  Selection s = select_device(DeviceChoice::automatic, broken);
  EXPECT_EQ(s.context, nullptr);
  EXPECT_NE(s.note.find("falling back to the CPU"), std::string::npos) << s.note;
  EXPECT_NE(s.note.find("no OpenCL platform"), std::string::npos) << s.note;
  EXPECT_THROW(select_device(DeviceChoice::opencl, broken), Error);
}

}  // namespace
}  // namespace ooc::kernels
