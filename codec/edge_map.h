// Maps keyed by an undirected edge (edge_key: the smaller vertex in the high half): the midpoint
// tables of 1:4 subdivision, built once per level with one entry per edge.
//
// Open addressing (tsl::robin_map) instead of std::unordered_map: a node-based map allocates once
// per entry, and from two threads those allocations contend on malloc's locks (measured: a tenth of
// ooc-build's time on the 2M sphere went to malloc). The hash mixes both halves of the key:
// libstdc++'s std::hash<uint64_t> is the identity, which a power-of-two table reduces to the low
// vertex alone.
#pragma once

#include <cstdint>

#include <tsl/robin_map.h>

namespace ooc::codec {

struct EdgeKeyHash {
  size_t operator()(uint64_t k) const {
    k ^= k >> 33;
    k *= 0xff51afd7ed558ccdULL;
    k ^= k >> 33;
    return static_cast<size_t>(k);
  }
};

template <class Value>
using EdgeMap = tsl::robin_map<uint64_t, Value, EdgeKeyHash>;

}  // namespace ooc::codec
