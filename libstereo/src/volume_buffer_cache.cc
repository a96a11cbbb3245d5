// Recycling allocator for cost-volume buffers. Volumes of tens to hundreds of MB come from mmap;
// every fresh page is zeroed by the kernel on first touch, which cost ~20 % of the CPU time of
// census > sgm > wta per KITTI frame (perf: clear_page_rep) although every stage overwrites the
// whole volume anyway. Freed buffers are therefore kept, up to a byte limit, and handed to the
// next volume they fit.
#include "volume_buffer_cache.h"

#include <cstdint>
#include <cstdlib>
#include <mutex>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "stereo/core/cost_volume.h"

namespace stereo {
namespace {

constexpr size_t kMinCachedBytes = size_t{1} << 20;  // small buffers: malloc recycles them well

struct Cache {
  std::mutex mutex;
  std::vector<std::pair<unsigned char*, size_t>> buffers;  // oldest first
  size_t bytes = 0;
  size_t limit = kDefaultVolumeCacheLimit;
};

// Never destroyed: volumes held by static objects may be freed after any static destructor ran.
Cache& TheCache() {
  static Cache* cache = new Cache;
  return *cache;
}

// Asks the kernel to back a fresh big buffer with transparent huge pages (fewer page faults:
// measured ~10-15 % of the pipeline's CPU time with 4 KiB pages). Advice only.
void AdviseHugePages(void* data, size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t kPage = 4096;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + kPage - 1) & ~(kPage - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kPage - 1);
  if (end > begin + (uintptr_t{2} << 20)) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

// Frees the oldest cached buffers until `bytes` stay; caller holds the mutex.
void TrimLocked(Cache* cache, size_t bytes) {
  size_t i = 0;
  while (cache->bytes > bytes && i < cache->buffers.size()) {
    std::free(cache->buffers[i].first);
    cache->bytes -= cache->buffers[i].second;
    ++i;
  }
  cache->buffers.erase(cache->buffers.begin(), cache->buffers.begin() + static_cast<std::ptrdiff_t>(i));
}

}  // namespace

namespace volume_cache {

unsigned char* Acquire(size_t bytes, size_t* capacity) {
  const size_t rounded = (bytes + 63) / 64 * 64;  // aligned_alloc needs a multiple of 64
  if (rounded >= kMinCachedBytes) {
    Cache& cache = TheCache();
    std::lock_guard<std::mutex> lock(cache.mutex);
    size_t best = cache.buffers.size();
    for (size_t i = 0; i < cache.buffers.size(); ++i) {
      const size_t c = cache.buffers[i].second;
      if (c >= rounded && (best == cache.buffers.size() || c < cache.buffers[best].second)) best = i;
    }
    if (best < cache.buffers.size()) {
      unsigned char* data = cache.buffers[best].first;
      *capacity = cache.buffers[best].second;
      cache.bytes -= *capacity;
      cache.buffers.erase(cache.buffers.begin() + static_cast<std::ptrdiff_t>(best));
      return data;
    }
  }
  auto* data = static_cast<unsigned char*>(std::aligned_alloc(64, rounded));
  if (data == nullptr) {
    // Cached buffers may be what is missing: free them and try once more.
    ReleaseCachedVolumeBuffers();
    data = static_cast<unsigned char*>(std::aligned_alloc(64, rounded));
    if (data == nullptr) return nullptr;
  }
  AdviseHugePages(data, rounded);  // before the first write, so the first touch gets huge pages
  *capacity = rounded;
  return data;
}

void Release(unsigned char* data, size_t capacity) {
  if (data == nullptr) return;
  if (capacity >= kMinCachedBytes) {
    Cache& cache = TheCache();
    std::lock_guard<std::mutex> lock(cache.mutex);
    if (capacity <= cache.limit) {
      TrimLocked(&cache, cache.limit - capacity);
      cache.buffers.emplace_back(data, capacity);
      cache.bytes += capacity;
      return;
    }
  }
  std::free(data);
}

}  // namespace volume_cache

size_t CachedVolumeBytes() {
  Cache& cache = TheCache();
  std::lock_guard<std::mutex> lock(cache.mutex);
  return cache.bytes;
}

void SetVolumeCacheLimit(size_t bytes) {
  Cache& cache = TheCache();
  std::lock_guard<std::mutex> lock(cache.mutex);
  cache.limit = bytes;
  TrimLocked(&cache, bytes);
}

void ReleaseCachedVolumeBuffers() {
  Cache& cache = TheCache();
  std::lock_guard<std::mutex> lock(cache.mutex);
  TrimLocked(&cache, 0);
}

}  // namespace stereo
