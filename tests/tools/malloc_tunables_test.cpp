#include <gtest/gtest.h>

#include "tools/malloc_tunables.h"

namespace ooc::tools {
namespace {

TEST(MallocTunables, AddsWhatIsMissingAndKeepsWhatTheEnvironmentSets) {
  EXPECT_EQ(viewer_malloc_tunables(nullptr, MallocArenas::one),
            "glibc.malloc.hugetlb=1:glibc.malloc.mmap_threshold=1073741824:glibc.malloc.trim_threshold=1073741824:"
            "glibc.malloc.top_pad=67108864:glibc.malloc.arena_max=1");
  EXPECT_EQ(viewer_malloc_tunables("", MallocArenas::one), viewer_malloc_tunables(nullptr, MallocArenas::one));
  // The user's own choices stay, in their place; only the missing ones are appended.
  EXPECT_EQ(viewer_malloc_tunables("glibc.malloc.hugetlb=0", MallocArenas::one),
            "glibc.malloc.hugetlb=0:glibc.malloc.mmap_threshold=1073741824:glibc.malloc.trim_threshold=1073741824:"
            "glibc.malloc.top_pad=67108864:glibc.malloc.arena_max=1");
  EXPECT_EQ(viewer_malloc_tunables("glibc.malloc.check=3:glibc.malloc.trim_threshold=5", MallocArenas::one),
            "glibc.malloc.check=3:glibc.malloc.trim_threshold=5:glibc.malloc.hugetlb=1:glibc.malloc.mmap_threshold=1073741824:"
            "glibc.malloc.top_pad=67108864:glibc.malloc.arena_max=1");
  // Applying it twice changes nothing (prefer_huge_pages() restarts only when it would); the user's
  // arena count stays.
  const std::string once = viewer_malloc_tunables("glibc.malloc.arena_max=2", MallocArenas::one);
  EXPECT_EQ(once.find("arena_max=1"), std::string::npos);
  EXPECT_EQ(viewer_malloc_tunables(once.c_str(), MallocArenas::one), once);
}

// The render service keeps glibc's arenas (and the rest of the tuning); a user's arena count still wins.
TEST(MallocTunables, TheServiceKeepsGlibcsArenas) {
  EXPECT_EQ(viewer_malloc_tunables(nullptr, MallocArenas::glibc_default),
            "glibc.malloc.hugetlb=1:glibc.malloc.mmap_threshold=1073741824:glibc.malloc.trim_threshold=1073741824:"
            "glibc.malloc.top_pad=67108864");
  EXPECT_EQ(viewer_malloc_tunables("glibc.malloc.arena_max=1", MallocArenas::glibc_default),
            "glibc.malloc.arena_max=1:glibc.malloc.hugetlb=1:glibc.malloc.mmap_threshold=1073741824:glibc.malloc.trim_threshold=1073741824:"
            "glibc.malloc.top_pad=67108864");
  const std::string once = viewer_malloc_tunables(nullptr, MallocArenas::glibc_default);
  EXPECT_EQ(viewer_malloc_tunables(once.c_str(), MallocArenas::glibc_default), once);
  // The front and the program's own restart choose by the program's file name.
  EXPECT_EQ(malloc_arenas_for(file_name_of("/usr/lib/ooc/libexec/ooc-serve")), MallocArenas::glibc_default);
  EXPECT_EQ(malloc_arenas_for(file_name_of("build/tools/ooc-serve")), MallocArenas::glibc_default);
  EXPECT_EQ(malloc_arenas_for("ooc-view"), MallocArenas::one);
  EXPECT_EQ(malloc_arenas_for("ooc-extract"), MallocArenas::one);
  EXPECT_EQ(malloc_arenas_for("ooc-bench-plan"), MallocArenas::one);
  EXPECT_EQ(file_name_of("ooc-serve"), "ooc-serve");
}

}  // namespace
}  // namespace ooc::tools
