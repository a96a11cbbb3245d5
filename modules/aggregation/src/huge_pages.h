// Private: ask the kernel to back a freshly allocated big buffer (a cost volume) with transparent
// huge pages. A new 60-120 MB volume otherwise costs ~15k-30k 4 KiB page faults per frame, which
// measured ~10-15% of the census > sgm > wta pipeline's CPU time on the build machine
// (THP in "madvise" mode). Advice only: no effect on contents, harmless when unsupported.
#pragma once

#include <cstddef>
#include <cstdint>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace stereo::internal {

// Call before the buffer is first written; [data, data + bytes) must be one allocation.
inline void AdviseHugePages(void* data, size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t kPage = 4096;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + kPage - 1) & ~(kPage - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kPage - 1);
  if (end > begin + (uintptr_t{2} << 20)) {
    madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);  // failure is harmless
  }
#else
  (void)data;
  (void)bytes;
#endif
}

}  // namespace stereo::internal
