#include "ooc/page_cache.h"

namespace ooc {

PageCache::PageCache(uint64_t budget_bytes) : budget_(budget_bytes) { stats_.budget_bytes = budget_bytes; }

uint64_t PageCache::new_owner() {
  std::lock_guard lock(mutex_);
  return next_owner_++;
}

PageCache::Page PageCache::get(uint64_t owner, uint64_t page, const Loader& load) {
  const Key key{owner, page};
  std::promise<Page> promise;
  {
    std::unique_lock lock(mutex_);
    auto it = entries_.find(key);
    if (it != entries_.end()) {
      ++stats_.hits;
      if (it->second.bytes > 0) lru_.splice(lru_.begin(), lru_, it->second.lru);
      std::shared_future<Page> pending = it->second.page;
      lock.unlock();
      return pending.get();  // waits while another thread loads it
    }
    ++stats_.misses;
    Entry e;
    e.page = promise.get_future().share();
    e.lru = lru_.end();
    entries_.emplace(key, std::move(e));
  }
  Page loaded;
  try {
    loaded = std::make_shared<const std::vector<uint8_t>>(load());
  } catch (...) {
    promise.set_exception(std::current_exception());
    std::lock_guard lock(mutex_);
    entries_.erase(key);
    throw;
  }
  promise.set_value(loaded);
  std::lock_guard lock(mutex_);
  auto it = entries_.find(key);
  // Counted as at least one byte so that a loaded entry is told apart from a loading one.
  const uint64_t bytes = std::max<uint64_t>(1, loaded->size());
  if (it == entries_.end()) return loaded;  // cleared meanwhile
  if (bytes > budget_) {
    entries_.erase(it);
    return loaded;
  }
  it->second.bytes = bytes;
  lru_.push_front(key);
  it->second.lru = lru_.begin();
  stats_.resident_bytes += bytes;
  ++stats_.pages;
  evict_locked();
  return loaded;
}

void PageCache::evict_locked() {
  while (stats_.resident_bytes > budget_ && !lru_.empty()) {
    const Key victim = lru_.back();
    lru_.pop_back();
    auto it = entries_.find(victim);
    stats_.resident_bytes -= it->second.bytes;
    --stats_.pages;
    ++stats_.evictions;
    entries_.erase(it);
  }
}

void PageCache::clear() {
  std::lock_guard lock(mutex_);
  for (auto it = entries_.begin(); it != entries_.end();) {
    if (it->second.bytes > 0) it = entries_.erase(it);
    else ++it;  // a load in flight finishes and is kept
  }
  lru_.clear();
  stats_.resident_bytes = 0;
  stats_.pages = 0;
}

PageCache::Stats PageCache::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

}  // namespace ooc
