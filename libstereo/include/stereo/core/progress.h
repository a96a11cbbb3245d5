// ProgressCounter: Context::progress for stages whose work runs on worker threads.
//
//   ProgressCounter progress(context, 2 * height);   // total work units, e.g. rows of two sweeps
//   ParallelFor(..., [&](int y0, int y1) { ...; progress.Add(y1 - y0); });
//
// Any thread may Add finished units (one relaxed atomic add); only the thread that built the
// counter (the stage's calling thread, which takes part in ParallelFor) forwards the fraction to
// Context::progress, so the callback is never called concurrently nor from a worker, and what it
// sees never decreases. Reports are thinned to steps of at least 1/100. Finish(), on the calling
// thread once the work is done, reports 1 unless that was reported already.
#pragma once

#include <atomic>
#include <cstdint>
#include <thread>

#include "stereo/core/context.h"

namespace stereo {

class ProgressCounter {
 public:
  // `total_units` > 0; a context without a progress callback makes Add a counter only.
  ProgressCounter(const Context& context, int64_t total_units);
  ProgressCounter(const ProgressCounter&) = delete;
  ProgressCounter& operator=(const ProgressCounter&) = delete;

  // Thread-safe. Reports from the constructing thread only (see above).
  void Add(int64_t units);
  // Reports 1 (if not yet reported). Call from the constructing thread after the work.
  void Finish();

 private:
  const Context& context_;
  const int64_t total_;
  const std::thread::id owner_;
  std::atomic<int64_t> done_{0};
  double last_reported_ = 0.0;  // touched by the owner thread only
};

}  // namespace stereo
