// The recycling allocator (rules in buffer_allocator.h). One mutex guards the cache and the
// counters; memory is freed and obtained from the system outside it.
#include "stereo/base/buffer_allocator.h"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <mutex>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "stereo/base/error.h"

namespace stereo {
namespace {

constexpr size_t kAlignment = 64;
constexpr size_t kBestFitBytes = size_t{1} << 20;  // from here on: 64-byte rounding, best fit

struct Budget {
  uint64_t id;
  int64_t base_live;  // live bytes when the scope opened
  MemoryBudgetOptions options;
};

struct Allocator {
  std::mutex mutex;
  std::multimap<size_t, void*> cached;  // capacity -> buffer
  BufferUsage usage;
  size_t cache_limit = kDefaultBufferCacheLimit;
  int64_t live_high_water = 0;  // the footprint bound
  std::vector<Budget> budgets;  // open scopes, outermost first
  uint64_t next_budget_id = 1;
};

// Never destroyed: volumes and tensors held by static objects may die after any static destructor.
Allocator& TheAllocator() {
  static Allocator* allocator = new Allocator;
  return *allocator;
}

size_t Capacity(size_t bytes) {
  if (bytes == 0) bytes = 1;
  if (bytes <= 4096 || bytes >= kBestFitBytes) return (bytes + kAlignment - 1) / kAlignment * kAlignment;
  size_t power = 4096;
  while (power * 2 < bytes) power *= 2;
  const size_t quarter = power / 4;
  return (bytes + quarter - 1) / quarter * quarter;
}

void NoteLive(Allocator& a, int64_t delta) {
  BufferUsage& u = a.usage;
  u.live_bytes += delta;
  u.peak_live_bytes = std::max(u.peak_live_bytes, u.live_bytes);
  u.peak_total_bytes = std::max(u.peak_total_bytes, u.live_bytes + u.cached_bytes);
  a.live_high_water = std::max(a.live_high_water, u.live_bytes);
}

// Buffers of at least kBestFitBytes come straight from mmap and go back with munmap. Through
// malloc they would raise glibc's dynamic mmap threshold (to the largest block freed, up to
// 32 MiB), after which blocks below it come from the heap, whose freed pages stay resident: a
// LaC-GwcNet inference at 480x272 peaked at 553 MiB RSS that way against 343 MiB with mmap.
struct SystemBuffer {
  void* data;
  size_t capacity;
};

void* SystemAllocate(size_t size) {
#if defined(__linux__)
  if (size >= kBestFitBytes) {
    void* data = mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    return data == MAP_FAILED ? nullptr : data;
  }
#endif
  return std::aligned_alloc(kAlignment, size);
}

void SystemFree(void* data, size_t capacity) {
  if (data == nullptr) return;
#if defined(__linux__)
  if (capacity >= kBestFitBytes) {
    munmap(data, capacity);
    return;
  }
#endif
  std::free(data);
}

// Moves cached buffers, largest first, to *to_free until the cached bytes are at most `keep`.
void TrimCacheLocked(Allocator& a, int64_t keep, std::vector<SystemBuffer>* to_free) {
  while (a.usage.cached_bytes > keep && !a.cached.empty()) {
    auto last = std::prev(a.cached.end());
    a.usage.cached_bytes -= static_cast<int64_t>(last->first);
    to_free->push_back({last->second, last->first});
    a.cached.erase(last);
  }
}

void CheckBudgetsLocked(const Allocator& a, size_t capacity) {
  for (const Budget& b : a.budgets) {
    if (b.options.max_bytes == 0) continue;
    const int64_t needed = a.usage.live_bytes - b.base_live + static_cast<int64_t>(capacity);
    if (needed <= static_cast<int64_t>(b.options.max_bytes)) continue;
    throw ResourceError(b.options.what + " needs at least " + std::to_string(needed) +
                        " bytes but the memory budget is " + std::to_string(b.options.max_bytes) +
                        " bytes; raise the budget, or use a smaller disparity range or a smaller image/tile");
  }
}

bool BoundCacheLocked(const Allocator& a) {
  return a.budgets.empty() || a.budgets.back().options.bound_cache_to_live_peak;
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

void FreeAll(const std::vector<SystemBuffer>& buffers) {
  for (const SystemBuffer& b : buffers) SystemFree(b.data, b.capacity);
}

}  // namespace

void* AcquireBuffer(size_t bytes, size_t* capacity, bool may_trim_cache) {
  const size_t size = Capacity(bytes);
  Allocator& a = TheAllocator();
  std::vector<SystemBuffer> to_free;
  {
    std::lock_guard<std::mutex> lock(a.mutex);
    CheckBudgetsLocked(a, size);
    auto it = a.cached.lower_bound(size);
    // A large request takes the smallest cached buffer that fits, if it wastes under a quarter of
    // the request (as the size classes below 1 MiB): a 12 MiB activation must not pin a cached
    // 48 MiB volume, which would count (and stay resident) as 48 MiB until it is released.
    if (it != a.cached.end() && (it->first == size || (size >= kBestFitBytes && it->first - size <= size / 4))) {
      void* data = it->second;
      *capacity = it->first;
      a.usage.cached_bytes -= static_cast<int64_t>(it->first);
      a.cached.erase(it);
      a.usage.reuses++;
      NoteLive(a, static_cast<int64_t>(*capacity));
      return data;
    }
    a.usage.allocations++;
    // Counted as live first, so that the trim keeps room for this request under the bound.
    a.usage.live_bytes += static_cast<int64_t>(size);
    a.live_high_water = std::max(a.live_high_water, a.usage.live_bytes);
    if (may_trim_cache && BoundCacheLocked(a)) {
      TrimCacheLocked(a, a.live_high_water - a.usage.live_bytes, &to_free);
    }
    a.usage.live_bytes -= static_cast<int64_t>(size);
    NoteLive(a, static_cast<int64_t>(size));
  }
  FreeAll(to_free);
  void* data = SystemAllocate(size);
  if (data == nullptr) {
    ReleaseCachedBuffers();  // cached buffers may be what is missing
    data = SystemAllocate(size);
  }
  if (data == nullptr) {
    std::lock_guard<std::mutex> lock(a.mutex);
    a.usage.live_bytes -= static_cast<int64_t>(size);
    return nullptr;
  }
  if (size >= kBestFitBytes) AdviseHugePages(data, size);  // before the first touch
  *capacity = size;
  return data;
}

void ReleaseBuffer(void* data, size_t capacity) {
  if (data == nullptr) return;
  Allocator& a = TheAllocator();
  std::vector<SystemBuffer> to_free;
  {
    std::lock_guard<std::mutex> lock(a.mutex);
    a.usage.live_bytes -= static_cast<int64_t>(capacity);
    if (capacity <= a.cache_limit) {
      TrimCacheLocked(a, static_cast<int64_t>(a.cache_limit - capacity), &to_free);
      a.cached.emplace(capacity, data);
      a.usage.cached_bytes += static_cast<int64_t>(capacity);
      data = nullptr;
    }
  }
  FreeAll(to_free);
  SystemFree(data, capacity);
}

BufferUsage GetBufferUsage() {
  Allocator& a = TheAllocator();
  std::lock_guard<std::mutex> lock(a.mutex);
  return a.usage;
}

void ResetBufferPeaks() {
  Allocator& a = TheAllocator();
  std::lock_guard<std::mutex> lock(a.mutex);
  a.usage.peak_live_bytes = a.usage.live_bytes;
  a.usage.peak_total_bytes = a.usage.live_bytes + a.usage.cached_bytes;
  a.live_high_water = a.usage.live_bytes;
}

void ReleaseCachedBuffers() {
  Allocator& a = TheAllocator();
  std::vector<SystemBuffer> to_free;
  {
    std::lock_guard<std::mutex> lock(a.mutex);
    TrimCacheLocked(a, 0, &to_free);
  }
  FreeAll(to_free);
}

void SetBufferCacheLimit(size_t bytes) {
  Allocator& a = TheAllocator();
  std::vector<SystemBuffer> to_free;
  {
    std::lock_guard<std::mutex> lock(a.mutex);
    a.cache_limit = bytes;
    TrimCacheLocked(a, static_cast<int64_t>(bytes), &to_free);
  }
  FreeAll(to_free);
}

bool MemoryBudgetOptions::IsValid(std::string* error) const {
  if (max_bytes > static_cast<size_t>(INT64_MAX)) {
    *error = "max_bytes must be at most " + std::to_string(INT64_MAX) + ", got " + std::to_string(max_bytes);
    return false;
  }
  if (what.empty()) {
    *error = "what must name the work the budget covers";
    return false;
  }
  return true;
}

ScopedMemoryBudget::ScopedMemoryBudget(const MemoryBudgetOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("memory budget: " + error);
  Allocator& a = TheAllocator();
  std::lock_guard<std::mutex> lock(a.mutex);
  id_ = a.next_budget_id++;
  a.budgets.push_back(Budget{id_, a.usage.live_bytes, options});
}

ScopedMemoryBudget::~ScopedMemoryBudget() {
  Allocator& a = TheAllocator();
  std::lock_guard<std::mutex> lock(a.mutex);
  a.budgets.erase(std::remove_if(a.budgets.begin(), a.budgets.end(), [&](const Budget& b) { return b.id == id_; }),
                  a.budgets.end());
}

}  // namespace stereo
