// A thread-safe cache of verified container pages under a byte budget, shared by every container
// (and every worker of the render service) that is opened with it.
//
// Eviction is least-recently-used over whole pages. A miss calls the caller's loader outside the lock;
// concurrent misses of one page call it once and share the result (or its exception, which is not
// cached: the next request tries again). A page larger than the budget is returned but never kept.
// The budget bounds the resident bytes of the pages the cache holds; pages still in use by a caller
// stay alive (shared ownership) after eviction until the caller drops them.
#pragma once

#include <cstdint>
#include <functional>
#include <future>
#include <list>
#include <memory>
#include <mutex>
#include <unordered_map>
#include <vector>

namespace ooc {

class PageCache {
 public:
  using Page = std::shared_ptr<const std::vector<uint8_t>>;
  using Loader = std::function<std::vector<uint8_t>()>;

  explicit PageCache(uint64_t budget_bytes);

  // A key space of its own for each container that uses the cache.
  uint64_t new_owner();
  // The page `page` of `owner`, from the cache or from `load` (then kept).
  Page get(uint64_t owner, uint64_t page, const Loader& load);
  // Drops every page (statistics are kept).
  void clear();

  struct Stats {
    uint64_t hits = 0, misses = 0, evictions = 0;
    uint64_t resident_bytes = 0, budget_bytes = 0;
    uint64_t pages = 0;
  };
  Stats stats() const;

 private:
  struct Key {
    uint64_t owner, page;
    bool operator==(const Key& o) const { return owner == o.owner && page == o.page; }
  };
  struct KeyHash {
    size_t operator()(const Key& k) const { return std::hash<uint64_t>()(k.owner * 0x9e3779b97f4a7c15ull ^ k.page); }
  };
  struct Entry {
    std::shared_future<Page> page;
    uint64_t bytes = 0;  // 0 while loading
    std::list<Key>::iterator lru;
  };
  void evict_locked();

  const uint64_t budget_;
  mutable std::mutex mutex_;
  std::unordered_map<Key, Entry, KeyHash> entries_;
  std::list<Key> lru_;  // most recent first; only loaded pages
  uint64_t next_owner_ = 1;
  Stats stats_;
};

}  // namespace ooc
