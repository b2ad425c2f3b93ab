// The partition the codec and kernel tests start from: `path` split into patches of at most
// `patch_faces` triangles, its spill files under `dir` (which must outlive the partition). Header-only:
// ooc_test_support links the core library alone, and the tests that include this link ooc::partition
// through ooc::codec.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "partition/partition.h"
#include "tests/test_support.h"

namespace ooc::test {

inline std::unique_ptr<partition::Partition> partition_of(const std::string& path, const ScratchDir& dir, uint32_t patch_faces) {
  partition::Options o;
  o.patch_faces = patch_faces;
  o.temp_dir = dir.path();
  return partition::Partition::build(path, o);
}

}  // namespace ooc::test
