#include "stereo/base/parallel.h"

#include <exception>
#include <map>
#include <memory>
#include <mutex>

#include <tbb/blocked_range.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

namespace stereo {
namespace {

int g_num_threads = 0;  // 0 = all cores

// One arena per thread count, created on first use and kept (arenas are cheap to keep and must
// outlive every call that runs in them).
tbb::task_arena& Arena(int threads) {
  static std::mutex mutex;
  static auto* arenas = new std::map<int, std::unique_ptr<tbb::task_arena>>;  // never destroyed
  std::lock_guard<std::mutex> lock(mutex);
  auto& arena = (*arenas)[threads];
  if (!arena) arena = std::make_unique<tbb::task_arena>(threads);
  return *arena;
}

}  // namespace

void SetNumThreads(int n) { g_num_threads = n > 0 ? n : 0; }

int NumThreads() { return g_num_threads > 0 ? g_num_threads : tbb::info::default_concurrency(); }

// Chunks are TBB tasks in an arena of NumThreads() threads, the caller being one of them. Unlike
// an OpenMP team, the call returns as soon as every chunk ran: on a loaded machine a worker that
// the OS does not schedule simply takes no chunk instead of holding everybody at the closing
// barrier for a time slice (measured ~10 ms per parallel loop with 2 threads under load).
void ParallelFor(int begin, int end, int grain, const std::function<void(int, int)>& body) {
  if (end <= begin) return;
  if (grain < 1) grain = 1;
  const int num_chunks = (end - begin + grain - 1) / grain;
  auto run_chunk = [&](int c) {
    const int b = begin + c * grain;
    body(b, b + grain < end ? b + grain : end);
  };
  const int threads = NumThreads();
  if (num_chunks == 1 || threads == 1) {
    for (int c = 0; c < num_chunks; ++c) run_chunk(c);
    return;
  }
  std::exception_ptr first_error;
  std::mutex error_mutex;
  Arena(threads).execute([&] {
    // Isolated: while this call waits for its chunks, its thread runs none of the caller's other
    // tasks (which could try to take a lock the caller holds).
    tbb::this_task_arena::isolate([&] {
      tbb::parallel_for(
          tbb::blocked_range<int>(0, num_chunks, 1),
          [&](const tbb::blocked_range<int>& range) {
            for (int c = range.begin(); c < range.end(); ++c) {
              try {
                run_chunk(c);
              } catch (...) {
                std::lock_guard<std::mutex> lock(error_mutex);
                if (!first_error) first_error = std::current_exception();
              }
            }
          },
          tbb::simple_partitioner());
    });
  });
  if (first_error) std::rethrow_exception(first_error);
}

}  // namespace stereo
