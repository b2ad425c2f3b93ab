// The front of a viewing program (ooc-view, ooc-serve, ooc-extract) or a builder (ooc-build,
// ooc-remesh): starts the program itself,
// libexec/<this file's name> beside this file, with glibc's malloc tuned through GLIBC_TUNABLES
// (tools/malloc_tunables.h: huge pages, freed large blocks kept in the heap, the program's arenas)
// unless OOC_HUGE_PAGES=0.
// The tunables must be set before the process starts, and starting the program once from here,
// rather than having it restart itself, loads its large libraries (llvmpipe's LLVM) once: about
// 0.1 s. The program keeps this process id (exec), so signals and exit codes are its own.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "tools/malloc_tunables.h"

int main(int /*argc*/, char** argv) {
  const std::string path = ooc::tools::own_executable();
  if (path.empty()) {
    std::fprintf(stderr, "%s: cannot find its own path (/proc/self/exe): %s\n", argv[0], std::strerror(errno));
    return 127;
  }
  const std::string name = ooc::tools::file_name_of(path);
  const std::string program = path.substr(0, path.size() - name.size()) + "libexec/" + name;
  const char* choice = std::getenv("OOC_HUGE_PAGES");
  if (!(choice && std::strcmp(choice, "0") == 0)) {
    const std::string wanted = ooc::tools::viewer_malloc_tunables(std::getenv("GLIBC_TUNABLES"), ooc::tools::malloc_arenas_for(name));
    setenv("GLIBC_TUNABLES", wanted.c_str(), 1);
  }
  execv(program.c_str(), argv);
  std::fprintf(stderr, "%s: cannot start %s: %s\n", argv[0], program.c_str(), std::strerror(errno));
  return 127;
}
