// glibc malloc's tunables for the viewing programs and the builders (header-only: tools/launcher.cpp has no
// other dependency). Transparent huge pages (hugetlb=1), large blocks taken from and freed back to the heap
// instead of mapped and unmapped each time (mmap_threshold and trim_threshold at 1 GiB), the heap grown 64
// MiB at a time (top_pad: glibc's default 128 KiB steps leave the heap too short for its 2 MiB pages to be
// huge, so a small model's first decode took a fault per 4 KiB: bunny's whole decode 18-27 ms -> 12-16 ms;
// BENCHMARKS.md), and for the programs that decode or build one model and end (ooc-view, ooc-extract,
// ooc-build, ooc-remesh) one arena for every thread (arena_max=1: the pool's threads build a batch plan's
// per-tile tables, and glibc deletes a thread arena's extra heaps as soon as they are free, whatever the
// trim threshold), so that one batch's freed tables serve the next batch's without new page faults. First
// touches of memory cost a fault and the kernel's zeroing, which on this project's virtualised machine
// dominate a decode (20M-face sphere: a batch plan 1.9-2.0 s with an arena per thread, 1.6 s with one;
// BENCHMARKS.md). The render service keeps glibc's arenas: its request threads and llvmpipe's allocate at
// once, and behind one arena's lock it answered 6-9% fewer cached frames per second (its later decodes
// fault no more either way).
#pragma once

#include <unistd.h>

#include <climits>
#include <cstring>
#include <string>

namespace ooc::tools {

enum class MallocArenas { one, glibc_default };

// The arenas of a program, by its file name: the render service keeps glibc's (above: why), every other
// program one. The front (tools/launcher.cpp) and the program's own restart (tools::prefer_huge_pages)
// both ask here, so that they agree.
inline MallocArenas malloc_arenas_for(const std::string& program) {
  return program == "ooc-serve" ? MallocArenas::glibc_default : MallocArenas::one;
}

// This process's executable (/proc/self/exe, links resolved); empty when it cannot be read.
inline std::string own_executable() {
  char self[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  return n > 0 ? std::string(self, static_cast<size_t>(n)) : std::string();
}

// A path's last component.
inline std::string file_name_of(const std::string& path) { return path.substr(path.rfind('/') + 1); }

// GLIBC_TUNABLES with these added to `current` (null: unset); a tunable `current` sets is kept.
inline std::string viewer_malloc_tunables(const char* current, MallocArenas arenas) {
  std::string out = current ? current : "";
  for (const char* tunable : {"glibc.malloc.hugetlb=1", "glibc.malloc.mmap_threshold=1073741824", "glibc.malloc.trim_threshold=1073741824",
                              "glibc.malloc.top_pad=67108864", "glibc.malloc.arena_max=1"}) {
    const std::string name(tunable, std::strchr(tunable, '=') + 1);
    if (arenas == MallocArenas::glibc_default && name == "glibc.malloc.arena_max=") continue;
    if (out.find(name) != std::string::npos) continue;
    out += (out.empty() ? "" : ":") + std::string(tunable);
  }
  return out;
}

}  // namespace ooc::tools
