#include "kernels/opencl.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <vector>

#include "ooc/container.h"
#include "ooc/error.h"
#include "ooc/io.h"

namespace ooc::kernels {

namespace embedded {
struct File {
  std::string_view name, text;
};
extern const File kFiles[];
extern const int kFileCount;
}  // namespace embedded

namespace {

const char* error_name(cl_int e) {
  switch (e) {
    case CL_DEVICE_NOT_FOUND: return "CL_DEVICE_NOT_FOUND";
    case CL_DEVICE_NOT_AVAILABLE: return "CL_DEVICE_NOT_AVAILABLE";
    case CL_COMPILER_NOT_AVAILABLE: return "CL_COMPILER_NOT_AVAILABLE";
    case CL_MEM_OBJECT_ALLOCATION_FAILURE: return "CL_MEM_OBJECT_ALLOCATION_FAILURE";
    case CL_OUT_OF_RESOURCES: return "CL_OUT_OF_RESOURCES";
    case CL_OUT_OF_HOST_MEMORY: return "CL_OUT_OF_HOST_MEMORY";
    case CL_BUILD_PROGRAM_FAILURE: return "CL_BUILD_PROGRAM_FAILURE";
    case CL_INVALID_VALUE: return "CL_INVALID_VALUE";
    case CL_INVALID_PLATFORM: return "CL_INVALID_PLATFORM";
    case CL_INVALID_DEVICE: return "CL_INVALID_DEVICE";
    case CL_INVALID_CONTEXT: return "CL_INVALID_CONTEXT";
    case CL_INVALID_COMMAND_QUEUE: return "CL_INVALID_COMMAND_QUEUE";
    case CL_INVALID_MEM_OBJECT: return "CL_INVALID_MEM_OBJECT";
    case CL_INVALID_BINARY: return "CL_INVALID_BINARY";
    case CL_INVALID_BUILD_OPTIONS: return "CL_INVALID_BUILD_OPTIONS";
    case CL_INVALID_PROGRAM: return "CL_INVALID_PROGRAM";
    case CL_INVALID_KERNEL_NAME: return "CL_INVALID_KERNEL_NAME";
    case CL_INVALID_KERNEL: return "CL_INVALID_KERNEL";
    case CL_INVALID_ARG_INDEX: return "CL_INVALID_ARG_INDEX";
    case CL_INVALID_ARG_VALUE: return "CL_INVALID_ARG_VALUE";
    case CL_INVALID_ARG_SIZE: return "CL_INVALID_ARG_SIZE";
    case CL_INVALID_KERNEL_ARGS: return "CL_INVALID_KERNEL_ARGS";
    case CL_INVALID_WORK_GROUP_SIZE: return "CL_INVALID_WORK_GROUP_SIZE";
    case CL_INVALID_GLOBAL_WORK_SIZE: return "CL_INVALID_GLOBAL_WORK_SIZE";
    case CL_INVALID_BUFFER_SIZE: return "CL_INVALID_BUFFER_SIZE";
    case -1001: return "no OpenCL platform (ICD loader found none)";
    default: return "unknown";
  }
}

std::string device_string(cl_device_id d, cl_device_info what) {
  size_t n = 0;
  if (clGetDeviceInfo(d, what, 0, nullptr, &n) != CL_SUCCESS || n == 0) return {};
  std::string s(n, '\0');
  clGetDeviceInfo(d, what, n, s.data(), nullptr);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

std::string platform_string(cl_platform_id p, cl_platform_info what) {
  size_t n = 0;
  if (clGetPlatformInfo(p, what, 0, nullptr, &n) != CL_SUCCESS || n == 0) return {};
  std::string s(n, '\0');
  clGetPlatformInfo(p, what, n, s.data(), nullptr);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

// A released-on-scope-exit OpenCL object.
template <class T, cl_int (*Release)(T)>
struct Owned {
  T value = nullptr;
  ~Owned() {
    if (value) Release(value);
  }
};

}  // namespace

void check(cl_int status, const char* what) {
  if (status != CL_SUCCESS)
    fail(ErrorKind::unsupported,
         std::string(what) + ": OpenCL error " + std::to_string(status) + " (" + error_name(status) + ")");
}

DeviceChoice parse_device_choice(const std::string& text) {
  if (text == "auto") return DeviceChoice::automatic;
  if (text == "opencl") return DeviceChoice::opencl;
  if (text == "cpu") return DeviceChoice::cpu;
  fail(ErrorKind::invalid_argument, "--device: '" + text + "' is not one of opencl, cpu, auto");
}

namespace {

// $XDG_CACHE_HOME/ooc or ~/.cache/ooc ("" when neither is set).
std::string cache_base() {
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg) return std::string(xdg) + "/ooc";
  if (const char* home = std::getenv("HOME"); home && *home) return std::string(home) + "/.cache/ooc";
  return "";
}

// A cached program binary: magic, the payload's XXH3-64, the payload (the driver's binary).
constexpr char kBinaryMagic[8] = {'O', 'O', 'C', 'B', 'I', 'N', '1', '\n'};
constexpr uint64_t kMaxBinaryBytes = uint64_t{256} << 20;

}  // namespace

void configure_kernel_cache() {
  if (const char* set = std::getenv("POCL_CACHE_DIR"); set && *set) return;
  const std::string base = cache_base();
  if (base.empty()) return;
  const std::string dir = base + "/pocl";
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (!ec) ::setenv("POCL_CACHE_DIR", dir.c_str(), 0);
}

std::string Context::binary_cache_path(std::string_view source, const std::string& options) const {
  if (const char* off = std::getenv("OOC_PROGRAM_CACHE"); off && std::string(off) == "0") return "";
  const std::string base = cache_base();
  if (base.empty()) return "";
  // Everything the binary depends on: the source, the options, and the driver that compiled it.
  std::string key(source);
  for (const std::string& part : {options, info_.platform, platform_string(platform_, CL_PLATFORM_VERSION), info_.name, info_.version,
                                  device_string(device_, CL_DRIVER_VERSION)})
    key += '\0' + part;
  char name[32];
  std::snprintf(name, sizeof name, "%016llx.bin",
                static_cast<unsigned long long>(checksum64({reinterpret_cast<const uint8_t*>(key.data()), key.size()})));
  return base + "/programs/" + name;
}

cl_program Context::build_from_binary(const std::string& path, const std::string& options) const {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return nullptr;
  std::vector<uint8_t> file;
  try {
    file = read_file(path, kMaxBinaryBytes);
  } catch (const Error&) {
    return nullptr;
  }
  if (file.size() <= 16 || std::memcmp(file.data(), kBinaryMagic, 8) != 0) return nullptr;
  uint64_t sum = 0;
  std::memcpy(&sum, file.data() + 8, 8);
  const size_t n = file.size() - 16;
  const uint8_t* binary = file.data() + 16;
  if (checksum64({binary, n}) != sum) return nullptr;  // torn or damaged: rebuilt from source
  cl_int status = CL_SUCCESS, e = CL_SUCCESS;
  cl_program p = clCreateProgramWithBinary(context_, 1, &device_, &n, &binary, &status, &e);
  if (e != CL_SUCCESS || status != CL_SUCCESS) {
    if (p) clReleaseProgram(p);
    return nullptr;
  }
  if (clBuildProgram(p, 1, &device_, options.c_str(), nullptr, nullptr) != CL_SUCCESS) {
    clReleaseProgram(p);
    return nullptr;
  }
  return p;
}

void Context::store_binary(cl_program program, const std::string& path) const {
  size_t n = 0;
  if (clGetProgramInfo(program, CL_PROGRAM_BINARY_SIZES, sizeof n, &n, nullptr) != CL_SUCCESS || n == 0 || n > kMaxBinaryBytes) return;
  std::vector<uint8_t> file(16 + n);
  unsigned char* binary = file.data() + 16;
  if (clGetProgramInfo(program, CL_PROGRAM_BINARIES, sizeof binary, &binary, nullptr) != CL_SUCCESS) return;
  std::memcpy(file.data(), kBinaryMagic, 8);
  const uint64_t sum = checksum64({binary, n});
  std::memcpy(file.data() + 8, &sum, 8);
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
  if (ec) return;
  try {
    write_file_atomically(path, file.data(), file.size());
  } catch (const Error&) {
    // A cache that cannot be written only costs the next run the compile.
  }
}

std::string_view kernel_source(std::string_view name) {
  for (int i = 0; i < embedded::kFileCount; ++i)
    if (embedded::kFiles[i].name == name) return embedded::kFiles[i].text;
  fail(ErrorKind::invalid_argument, "no embedded kernel named " + std::string(name));
}

Context::~Context() {
  if (queue_) clReleaseCommandQueue(queue_);
  if (context_) clReleaseContext(context_);
}

std::unique_ptr<Context> Context::open() {
  configure_kernel_cache();
  std::unique_ptr<Context> c(new Context());
  cl_uint platforms = 0;
  const cl_int s = clGetPlatformIDs(0, nullptr, &platforms);
  if (s != CL_SUCCESS || platforms == 0)
    fail(ErrorKind::unsupported, "no OpenCL platform is installed (clGetPlatformIDs: " + std::string(error_name(s)) + ")");
  std::vector<cl_platform_id> ids(platforms);
  check(clGetPlatformIDs(platforms, ids.data(), nullptr), "clGetPlatformIDs");
  for (cl_platform_id p : ids) {
    cl_uint n = 0;
    if (clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, 0, nullptr, &n) != CL_SUCCESS || n == 0) continue;
    std::vector<cl_device_id> devices(n);
    check(clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, n, devices.data(), nullptr), "clGetDeviceIDs");
    c->platform_ = p;
    c->device_ = devices[0];
    break;
  }
  if (!c->device_) fail(ErrorKind::unsupported, "no OpenCL device on any of the " + std::to_string(platforms) + " platforms");
  c->info_.platform = platform_string(c->platform_, CL_PLATFORM_NAME);
  c->info_.name = device_string(c->device_, CL_DEVICE_NAME);
  c->info_.version = device_string(c->device_, CL_DEVICE_VERSION);
  cl_uint units = 0;
  cl_ulong memory = 0;
  clGetDeviceInfo(c->device_, CL_DEVICE_MAX_COMPUTE_UNITS, sizeof units, &units, nullptr);
  clGetDeviceInfo(c->device_, CL_DEVICE_GLOBAL_MEM_SIZE, sizeof memory, &memory, nullptr);
  c->info_.compute_units = units;
  c->info_.global_memory = memory;
  cl_int e = CL_SUCCESS;
  c->context_ = clCreateContext(nullptr, 1, &c->device_, nullptr, nullptr, &e);
  check(e, "clCreateContext");
  c->queue_ = clCreateCommandQueue(c->context_, c->device_, 0, &e);
  check(e, "clCreateCommandQueue");

  // Self-test: the device must compute a known result.
  Owned<cl_program, clReleaseProgram> program{c->build("selftest.cl")};
  Owned<cl_kernel, clReleaseKernel> kernel{clCreateKernel(program.value, "selftest", &e)};
  check(e, "clCreateKernel(selftest)");
  constexpr int n = 1000;
  std::vector<cl_int> in(n), out(n, 0);
  for (int i = 0; i < n; ++i) in[i] = i * 7 - 300;
  Owned<cl_mem, clReleaseMemObject> a{clCreateBuffer(c->context_, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof(cl_int) * n, in.data(), &e)};
  check(e, "clCreateBuffer");
  Owned<cl_mem, clReleaseMemObject> b{clCreateBuffer(c->context_, CL_MEM_WRITE_ONLY, sizeof(cl_int) * n, nullptr, &e)};
  check(e, "clCreateBuffer");
  const cl_int count = n;
  check(clSetKernelArg(kernel.value, 0, sizeof(cl_mem), &a.value), "clSetKernelArg");
  check(clSetKernelArg(kernel.value, 1, sizeof(cl_mem), &b.value), "clSetKernelArg");
  check(clSetKernelArg(kernel.value, 2, sizeof(cl_int), &count), "clSetKernelArg");
  const size_t global = 1024;
  check(clEnqueueNDRangeKernel(c->queue_, kernel.value, 1, nullptr, &global, nullptr, 0, nullptr, nullptr), "clEnqueueNDRangeKernel");
  check(clEnqueueReadBuffer(c->queue_, b.value, CL_TRUE, 0, sizeof(cl_int) * n, out.data(), 0, nullptr, nullptr), "clEnqueueReadBuffer");
  for (int i = 0; i < n; ++i)
    if (out[i] != in[i] * 3 + (i ^ 5))
      fail(ErrorKind::unsupported, "OpenCL device " + c->info_.name + " failed its self-test (element " + std::to_string(i) + ")");
  return c;
}

cl_program Context::build(std::string_view name, const std::string& options) const {
  const std::string_view text = kernel_source(name);
  const std::string cached = binary_cache_path(text, options);
  if (!cached.empty())
    if (cl_program p = build_from_binary(cached, options)) return p;
  const char* src = text.data();
  const size_t len = text.size();
  cl_int e = CL_SUCCESS;
  cl_program p = clCreateProgramWithSource(context_, 1, &src, &len, &e);
  check(e, "clCreateProgramWithSource");
  const cl_int built = clBuildProgram(p, 1, &device_, options.c_str(), nullptr, nullptr);
  if (built != CL_SUCCESS) {
    size_t n = 0;
    clGetProgramBuildInfo(p, device_, CL_PROGRAM_BUILD_LOG, 0, nullptr, &n);
    std::string log(n, '\0');
    clGetProgramBuildInfo(p, device_, CL_PROGRAM_BUILD_LOG, n, log.data(), nullptr);
    clReleaseProgram(p);
    fail(ErrorKind::unsupported, "building kernels/" + std::string(name) + " failed (" + error_name(built) + "):\n" + log);
  }
  if (!cached.empty()) store_binary(p, cached);
  return p;
}

Selection select_device(DeviceChoice choice, const std::function<std::unique_ptr<Context>()>& open) {
  Selection s;
  if (choice == DeviceChoice::cpu) {
    s.note = "decoding on the CPU (C++ path), as asked";
    return s;
  }
  try {
    s.context = open();
    s.note = "decoding with OpenCL on " + s.context->info().name + " (" + s.context->info().platform + ")";
  } catch (const Error& e) {
    if (choice == DeviceChoice::opencl) throw;
    s.note = std::string("no usable OpenCL device, falling back to the CPU (C++ path): ") + e.what();
  }
  return s;
}

}  // namespace ooc::kernels
