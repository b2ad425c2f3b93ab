// The OpenCL side of ooc: opening a device (PoCL's CPU device here, any GPU elsewhere), building the
// kernels that are embedded in the binary from kernels/*.cl, and the device choice of the tools.
//
// Contracts: every OpenCL failure throws ooc::Error naming the call and the OpenCL error code (and
// the build log for program builds). open() verifies the device by running the embedded self-test
// kernel, so that `--device auto` falls back to the C++ path on a broken driver as well as on a
// missing one. PoCL's kernel cache is pointed at a per-user directory so that a second run does not
// recompile (configure_kernel_cache(), called by open()), and built programs are kept there as
// binaries (Context::build()), so that a second run does not even preprocess them.
#pragma once

#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#include <CL/cl.h>

#include <functional>
#include <memory>
#include <string>
#include <string_view>

namespace ooc::kernels {

enum class DeviceChoice { automatic, opencl, cpu };
DeviceChoice parse_device_choice(const std::string& text);  // "auto", "opencl", "cpu"; throws otherwise

struct DeviceInfo {
  std::string platform, name, version;
  unsigned compute_units = 0;
  uint64_t global_memory = 0;
};

class Context {
 public:
  // Opens the first device of the first platform that has one. Throws Error(unsupported) when there
  // is none or when the self-test fails; the message says why.
  static std::unique_ptr<Context> open();
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const DeviceInfo& info() const { return info_; }
  cl_context context() const { return context_; }
  cl_command_queue queue() const { return queue_; }
  cl_device_id device() const { return device_; }

  // Builds one of the embedded programs (by file name, e.g. "selftest.cl"). The caller releases it.
  // The binary is cached per user (binary_cache_path()): PoCL's own cache still preprocesses the
  // source on every build, which costs a first frame ~30 ms a program; a cached binary that is
  // damaged or refused by the driver is rebuilt from source and replaced.
  cl_program build(std::string_view name, const std::string& options = "") const;
  // Where build() keeps the binary of `source` built with `options` on this device and driver:
  // $XDG_CACHE_HOME/ooc/programs (or ~/.cache/ooc/programs), "" when there is no such directory or
  // OOC_PROGRAM_CACHE=0.
  std::string binary_cache_path(std::string_view source, const std::string& options) const;

 private:
  Context() = default;
  cl_program build_from_binary(const std::string& path, const std::string& options) const;  // null: not usable
  void store_binary(cl_program program, const std::string& path) const;
  cl_platform_id platform_ = nullptr;
  cl_device_id device_ = nullptr;
  cl_context context_ = nullptr;
  cl_command_queue queue_ = nullptr;
  DeviceInfo info_;
};

// Sets POCL_CACHE_DIR to $XDG_CACHE_HOME/ooc/pocl (or ~/.cache/ooc/pocl) unless it is already set
// (PoCL compiles a kernel's work-group functions on first use and caches them there).
void configure_kernel_cache();

// The source of an embedded kernel file; throws if there is none by that name.
std::string_view kernel_source(std::string_view name);

// Throws an ooc::Error for a failed OpenCL call: "<what>: OpenCL error <code> (<name>)".
void check(cl_int status, const char* what);

// The outcome of a device choice: a context, or the reason for running on the CPU path.
struct Selection {
  std::unique_ptr<Context> context;  // null: use the C++ path
  std::string note;                  // what was chosen and, on a fallback, why
};
// `opencl` throws when no device works; `auto` falls back with a note; `cpu` never opens a device.
// `open` opens the device (tests replace it to exercise the fallback).
Selection select_device(DeviceChoice choice, const std::function<std::unique_ptr<Context>()>& open = Context::open);

}  // namespace ooc::kernels
