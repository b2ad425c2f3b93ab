// A parallel loop whose bodies may throw without cutting short the parallel work nested in the others.
//
// When a body of tbb::parallel_for throws, TBB cancels the loop's task group, and with it every parallel
// loop nested in the bodies still running: those return early, silently, with part of their work
// undone, and the bodies that called them go on with partial results (found as a crash when a build
// was stopped with SIGTERM: a remesher's nearest-point table, half filled, indexed a triangle that did
// not exist).
//
// Contract: body(i) runs for i in [begin, end) in the pool; once a body has thrown, the bodies not yet
// started are skipped, the running ones finish undisturbed, and the first exception caught is
// rethrown when all have returned. With no exception it is tbb::parallel_for.
#pragma once

#include <atomic>
#include <exception>
#include <mutex>

#include <tbb/parallel_for.h>

namespace ooc {

template <class Index, class Body>
void parallel_for_uncancelled(Index begin, Index end, const Body& body) {
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex mutex;
  tbb::parallel_for(begin, end, [&](Index i) {
    if (failed.load(std::memory_order_relaxed)) return;
    try {
      body(i);
    } catch (...) {
      std::lock_guard lock(mutex);
      if (!error) error = std::current_exception();
      failed.store(true, std::memory_order_relaxed);
    }
  });
  if (error) std::rethrow_exception(error);
}

}  // namespace ooc
