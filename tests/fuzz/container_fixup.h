// For fuzzing the container reader past its checksums: recomputes the header, index and page
// checksums of a (mutated) container wherever its header makes them findable, so that mutations of
// the header fields, the index and the tile data reach the parsers and the decoder instead of stopping
// at a checksum mismatch. Shared by the fuzzer and the corpus test.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "ooc/container.h"
#include "ooc/error.h"

namespace ooc::fuzz {

inline void fix_container_checksums(std::vector<uint8_t>& file) {
  constexpr size_t kHeader = 168;
  if (file.size() < kHeader) return;
  auto u32 = [&](size_t at) {
    uint32_t v;
    std::memcpy(&v, file.data() + at, 4);
    return v;
  };
  auto u64 = [&](size_t at) {
    uint64_t v;
    std::memcpy(&v, file.data() + at, 8);
    return v;
  };
  auto put64 = [&](size_t at, uint64_t v) { std::memcpy(file.data() + at, &v, 8); };
  const uint32_t header_bytes = u32(20);
  if (header_bytes < kHeader || header_bytes > file.size() || header_bytes > 4096) return;
  put64(32, file.size());  // file_bytes
  const uint64_t data_offset = u64(40), data_bytes = u64(48), index_offset = u64(56), index_bytes = u64(64);
  auto seal = [&] {
    if (index_offset <= file.size() && index_bytes <= file.size() - index_offset)
      put64(72, checksum64(std::span<const uint8_t>(file.data() + index_offset, index_bytes)));
    put64(header_bytes - 8, checksum64(std::span<const uint8_t>(file.data(), header_bytes - 8)));
  };
  seal();
  // The page checksums, then the tile blocks' checksums, end the index: recompute them when the index
  // parses.
  if (index_offset > file.size() || index_bytes > file.size() - index_offset || data_offset > file.size() || data_bytes > file.size() - data_offset)
    return;
  try {
    const uint64_t blocks_offset = index_offset + index_bytes;
    const ContainerIndex index =
        parse_index_directory(std::span<const uint8_t>(file.data() + index_offset, index_bytes), data_offset, data_bytes, blocks_offset, "fuzz");
    const uint64_t pages = index.page_checksum.size(), blocks = index.blocks.size();
    if ((pages + blocks) * 4 > index_bytes) return;
    const uint64_t sums = index_offset + index_bytes - 4 * (pages + blocks);
    for (uint64_t p = 0; p < pages; ++p) {
      const uint64_t begin = p * kPageBytes, size = std::min<uint64_t>(kPageBytes, data_bytes - begin);
      const auto sum = static_cast<uint32_t>(checksum64(std::span<const uint8_t>(file.data() + data_offset + begin, size)));
      std::memcpy(file.data() + sums + 4 * p, &sum, 4);
    }
    for (uint64_t b = 0; b < blocks; ++b) {
      const TileBlock& block = index.blocks[b];
      if (block.offset > file.size() || block.bytes > file.size() - block.offset) break;
      const auto sum = static_cast<uint32_t>(checksum64(std::span<const uint8_t>(file.data() + block.offset, block.bytes)));
      std::memcpy(file.data() + sums + 4 * (pages + b), &sum, 4);
    }
    seal();
  } catch (const Error&) {
  }
}

}  // namespace ooc::fuzz
