// The front of a viewing program (ooc-view, ooc-serve, ooc-extract): starts the program itself,
// libexec/<this file's name> beside this file, with glibc's malloc tuned through GLIBC_TUNABLES
// (tools/malloc_tunables.h: huge pages, freed large blocks kept in the heap, one arena unless the build
// defines OOC_GLIBC_MALLOC_ARENAS for this program) unless OOC_HUGE_PAGES=0.
// The tunables must be set before the process starts, and starting the program once from here,
// rather than having it restart itself, loads its large libraries (llvmpipe's LLVM) once: about
// 0.1 s. The program keeps this process id (exec), so signals and exit codes are its own.
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "tools/malloc_tunables.h"

int main(int /*argc*/, char** argv) {
  char self[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0) {
    std::fprintf(stderr, "%s: cannot find its own path (/proc/self/exe): %s\n", argv[0], std::strerror(errno));
    return 127;
  }
  self[n] = '\0';
  const std::string path(self);
  const size_t slash = path.rfind('/');
  const std::string program = path.substr(0, slash) + "/libexec/" + path.substr(slash + 1);
  const char* choice = std::getenv("OOC_HUGE_PAGES");
  if (!(choice && std::strcmp(choice, "0") == 0)) {
#ifdef OOC_GLIBC_MALLOC_ARENAS
    constexpr auto arenas = ooc::tools::MallocArenas::glibc_default;
#else
    constexpr auto arenas = ooc::tools::MallocArenas::one;
#endif
    const std::string wanted = ooc::tools::viewer_malloc_tunables(std::getenv("GLIBC_TUNABLES"), arenas);
    setenv("GLIBC_TUNABLES", wanted.c_str(), 1);
  }
  execv(program.c_str(), argv);
  std::fprintf(stderr, "%s: cannot start %s: %s\n", argv[0], program.c_str(), std::strerror(errno));
  return 127;
}
