// Sorting by an unsigned 64-bit key with a least-significant-digit radix sort (16-bit digits): stable,
// so items with equal keys keep their order, which makes the result std::stable_sort's by that key
// (and std::sort's wherever equal keys mean equal items, or the items with equal keys are already in
// order). The patch- and level-sized sorts of the remesher, the coder and the spatial index use it:
// for hundreds of thousands of keys it is several times cheaper than a comparison sort. A digit that
// every key shares (the high ones of small keys) costs one counting pass and no move.
#pragma once

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

namespace ooc {

// Below this many items the comparison sort is cheaper than the digit passes (each clears 2^16 counts).
constexpr size_t kRadixSortFrom = 4096;

// Sorts `items` by key(item) (a uint64_t), stably. `scratch` is the caller's, so that a loop of sorts
// keeps its memory; its contents are overwritten. Fewer than 2^32 items.
template <class T, class Key>
void radix_sort_by_key(std::vector<T>& items, Key&& key, std::vector<T>& scratch) {
  const size_t n = items.size();
  if (n < kRadixSortFrom) {
    std::stable_sort(items.begin(), items.end(), [&](const T& a, const T& b) { return key(a) < key(b); });
    return;
  }
  scratch.resize(n);
  std::vector<uint32_t> count(size_t{1} << 16);
  for (int shift = 0; shift < 64; shift += 16) {
    std::fill(count.begin(), count.end(), 0);
    for (const T& item : items) ++count[(key(item) >> shift) & 0xffff];
    if (count[(key(items[0]) >> shift) & 0xffff] == n) continue;
    uint32_t sum = 0;
    for (uint32_t& c : count) sum += std::exchange(c, sum);
    for (const T& item : items) scratch[count[(key(item) >> shift) & 0xffff]++] = item;
    items.swap(scratch);
  }
}

template <class T, class Key>
void radix_sort_by_key(std::vector<T>& items, Key&& key) {
  std::vector<T> scratch;
  radix_sort_by_key(items, key, scratch);
}

// Sorts unsigned 64-bit values ascending (std::sort's result).
inline void radix_sort(std::vector<uint64_t>& values) {
  radix_sort_by_key(values, [](uint64_t v) { return v; });
}

}  // namespace ooc
