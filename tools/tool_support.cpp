#include "tools/tool_support.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <new>
#include <optional>
#include <sstream>

#include "ooc/error.h"
#include "ooc/io.h"
#include "ooc/memory.h"
#include "tools/malloc_tunables.h"

namespace ooc::tools {

int run(CLI::App& app, int argc, char** argv, const std::function<int()>& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: error: %s\nRun with --help for more information.\n", app.get_name().c_str(), e.what());
    return 2;
  }
  install_interrupt_handler();
  const std::string name = app.get_name();
  try {
    return body();
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: %s: %s\n", name.c_str(), e.kind() == ErrorKind::cancelled ? "stopped" : "error", e.what());
    return e.kind() == ErrorKind::cancelled ? 130 : (e.kind() == ErrorKind::invalid_argument ? 2 : 1);
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: error: out of memory\n", name.c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(), e.what());
    return 1;
  }
}

CLI::Validator byte_size_validator() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        try {
          parse_byte_size(s);
          return {};
        } catch (const Error& e) {
          return e.what();
        }
      },
      "SIZE", "byte size");
}

namespace {

// `s` as a whole finite number, or nothing.
std::optional<double> finite_number(const std::string& s) {
  char* end = nullptr;
  const double x = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || !std::isfinite(x)) return std::nullopt;
  return x;
}

}  // namespace

CLI::Validator finite_range(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& s) -> std::string {
        const std::optional<double> x = finite_number(s);
        if (!x) return "'" + s + "' is not a finite number";
        if (*x < lo || *x > hi) {
          std::ostringstream o;
          o << "value " << s << " not in [" << lo << ", " << hi << "]";
          return o.str();
        }
        return {};
      },
      "FLOAT", "finite number");
}

CLI::Validator positive_finite() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        const std::optional<double> x = finite_number(s);
        if (!x || !(*x > 0)) return "'" + s + "' is not a positive finite number";
        return {};
      },
      "FLOAT", "positive number");
}

}  // namespace ooc::tools

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace ooc::tools {

uint64_t parse_count(const std::string& text, const std::string& what) {
  auto bad = [&]() -> uint64_t {
    fail(ErrorKind::invalid_argument, what + ": '" + text + "' is not a count (examples: 2000000, 2M, 1.5G, 1e9)");
  };
  if (text.empty()) return bad();
  double scale = 1;
  std::string number = text;
  switch (text.back()) {
    case 'k': case 'K': scale = 1e3; number.pop_back(); break;
    case 'm': case 'M': scale = 1e6; number.pop_back(); break;
    case 'g': case 'G': scale = 1e9; number.pop_back(); break;
    default: break;
  }
  if (number.empty() || number[0] == '-' || number[0] == '+') return bad();
  double v = 0;
  try {
    size_t used = 0;
    v = std::stod(number, &used);
    if (used != number.size()) return bad();
  } catch (...) {
    return bad();
  }
  v *= scale;
  if (!std::isfinite(v) || v < 0 || v > 1.8e19 || v != std::floor(v)) return bad();
  return static_cast<uint64_t>(v);
}

namespace {

// "" when `text` is a valid --levels value, else why not.
std::string levels_problem(const std::string& text, int most) {
  if (text == "auto") return "";
  const bool digits = !text.empty() && text.size() <= 2 && std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
  if (digits && std::stoi(text) <= most) return "";
  return "'" + text + "' is neither auto nor a whole number from 0 to " + std::to_string(most);
}

}  // namespace

CLI::Validator levels_validator(int most) {
  return CLI::Validator([most](std::string& text) { return levels_problem(text, most); }, "auto|0.." + std::to_string(most));
}

int parse_levels(const std::string& text, int most) {
  const std::string problem = levels_problem(text, most);
  if (!problem.empty()) fail(ErrorKind::invalid_argument, "--levels: " + problem);
  return text == "auto" ? -1 : std::stoi(text);
}

void skip_heap_head() {
  static void* filler = nullptr;  // kept (reachable) for the life of the process
  if (filler) return;
  constexpr uintptr_t kHugePage = uintptr_t{2} << 20;
  // A block this large comes from the top of the heap this early (nothing that large was freed yet), and
  // freed it goes back there: where the next large block will start.
  void* probe = std::malloc(size_t{256} << 10);
  if (!probe) return;
  const auto at = reinterpret_cast<uintptr_t>(probe);
  std::free(probe);
  const uintptr_t gap = (kHugePage - at % kHugePage) % kHugePage;
  constexpr uintptr_t kChunkHeaders = 64;  // malloc's bookkeeping before and after a block
  if (gap > 4096 + kChunkHeaders) filler = std::malloc(gap - kChunkHeaders);
}

void prefer_huge_pages(char** argv) {
  const char* choice = std::getenv("OOC_HUGE_PAGES");
  if (choice && std::string(choice) == "0") return;
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  const std::string current = tunables ? tunables : "";
  const std::string wanted = viewer_malloc_tunables(tunables, malloc_arenas_for(file_name_of(own_executable())));
  if (wanted == current) {  // already chosen (or restarted)
    skip_heap_head();
    return;
  }
  if (setenv("GLIBC_TUNABLES", wanted.c_str(), 1) != 0) return;
  execv("/proc/self/exe", argv);
  unsetenv("GLIBC_TUNABLES");  // the restart failed: go on as we are
  if (tunables) setenv("GLIBC_TUNABLES", current.c_str(), 1);
}

Vec3d parse_vec3(const std::string& text, const std::string& what) {
  Vec3d v{};
  char comma1 = 0, comma2 = 0, rest = 0;
  if (std::sscanf(text.c_str(), "%lf %c %lf %c %lf %c", &v.x, &comma1, &v.y, &comma2, &v.z, &rest) != 5 || comma1 != ',' ||
      comma2 != ',' || !std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z))
    fail(ErrorKind::invalid_argument, what + ": expected three finite numbers x,y,z (got \"" + text + "\")");
  return v;
}

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace ooc::tools
