#include "stereo/core/parallel.h"

#include <exception>
#include <mutex>

#include <omp.h>

namespace stereo {
namespace {
int g_num_threads = 0;  // 0 = all cores
}

void SetNumThreads(int n) { g_num_threads = n > 0 ? n : 0; }

int NumThreads() { return g_num_threads > 0 ? g_num_threads : omp_get_num_procs(); }

void ParallelFor(int begin, int end, int grain, const std::function<void(int, int)>& body) {
  if (end <= begin) return;
  if (grain < 1) grain = 1;
  const int num_chunks = (end - begin + grain - 1) / grain;
  if (num_chunks == 1 || NumThreads() == 1) {
    for (int c = 0; c < num_chunks; ++c) {
      const int b = begin + c * grain;
      body(b, b + grain < end ? b + grain : end);
    }
    return;
  }
  std::exception_ptr first_error;
  std::mutex error_mutex;
#pragma omp parallel for schedule(dynamic, 1) num_threads(NumThreads())
  for (int c = 0; c < num_chunks; ++c) {
    const int b = begin + c * grain;
    try {
      body(b, b + grain < end ? b + grain : end);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!first_error) first_error = std::current_exception();
    }
  }
  if (first_error) std::rethrow_exception(first_error);
}

}  // namespace stereo
