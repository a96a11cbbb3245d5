// The one place that decides parallelism.
//
// ParallelFor splits [begin, end) into chunks whose boundaries depend only on the range and the
// grain, never on the number of threads, so any per-chunk reduction or write pattern gives
// bit-identical results for 1 or N threads. Chunks run as TBB tasks (the caller takes part).
#pragma once

#include <functional>

namespace stereo {

// Sets the worker count for all subsequent ParallelFor calls; n <= 0 means all cores.
void SetNumThreads(int n);
int NumThreads();

// Calls body(chunk_begin, chunk_end) for consecutive chunks of at most `grain` items covering
// [begin, end). Chunks may run concurrently; each runs exactly once. Exceptions thrown by body
// are rethrown (the first one) after all chunks finished.
void ParallelFor(int begin, int end, int grain, const std::function<void(int, int)>& body);

}  // namespace stereo
