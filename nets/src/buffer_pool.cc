#include "buffer_pool.h"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <vector>

#include "stereo/nn/autograd.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn {
namespace {

// Cached bytes above this are returned to the system: a training step on LaC-sized inputs keeps
// far less than this alive, and an inference session should not pin memory forever.
constexpr size_t kMaxCachedBytes = size_t{1} << 30;
constexpr size_t kAlignment = 64;

struct Pool {
  std::mutex mutex;
  std::map<size_t, std::vector<void*>> free_lists;
  BufferPoolStats stats;
  PoolUsage usage;
  // High-water mark of live bytes since the last ResetPoolPeaks: the footprint bound of the cache.
  int64_t live_high_water = 0;
  bool footprint_bound = true;
};

Pool& GetPool() {
  static Pool* pool = new Pool();  // leaked on purpose: tensors may die during static teardown
  return *pool;
}

// Size classes: multiples of 64 bytes up to 4 KiB, then powers of two split into quarters, so
// the waste is below 25% and similar shapes share buffers.
size_t SizeClass(size_t bytes) {
  if (bytes == 0) bytes = 1;
  if (bytes <= 4096) return (bytes + kAlignment - 1) / kAlignment * kAlignment;
  size_t power = 4096;
  while (power * 2 < bytes) power *= 2;
  const size_t quarter = power / 4;
  return (bytes + quarter - 1) / quarter * quarter;
}

void NoteLive(Pool& pool, int64_t delta) {
  PoolUsage& u = pool.usage;
  u.live_bytes += delta;
  u.peak_live_bytes = std::max(u.peak_live_bytes, u.live_bytes);
  u.peak_total_bytes = std::max(u.peak_total_bytes, u.live_bytes + u.cached_bytes);
  pool.live_high_water = std::max(pool.live_high_water, u.live_bytes);
}

// Frees cached buffers, largest class first, until live + cached <= live_high_water (called with
// the new request already counted as live). Appends the pointers to *to_free (freed unlocked).
void TrimToHighWater(Pool& pool, std::vector<void*>* to_free) {
  auto it = pool.free_lists.end();
  while (pool.usage.live_bytes + pool.usage.cached_bytes > pool.live_high_water && it != pool.free_lists.begin()) {
    --it;
    std::vector<void*>& list = it->second;
    while (!list.empty() && pool.usage.live_bytes + pool.usage.cached_bytes > pool.live_high_water) {
      to_free->push_back(list.back());
      list.pop_back();
      pool.usage.cached_bytes -= static_cast<int64_t>(it->first);
    }
  }
  pool.stats.cached_bytes = pool.usage.cached_bytes;
}

}  // namespace

void* PoolAllocate(size_t bytes) {
  const size_t size = SizeClass(bytes);
  Pool& pool = GetPool();
  std::vector<void*> to_free;
  {
    std::lock_guard<std::mutex> lock(pool.mutex);
    auto it = pool.free_lists.find(size);
    if (it != pool.free_lists.end() && !it->second.empty()) {
      void* data = it->second.back();
      it->second.pop_back();
      pool.stats.reuses++;
      pool.usage.cached_bytes -= static_cast<int64_t>(size);
      pool.stats.cached_bytes = pool.usage.cached_bytes;
      NoteLive(pool, static_cast<int64_t>(size));
      return data;
    }
    pool.stats.allocations++;
    pool.usage.live_bytes += static_cast<int64_t>(size);
    pool.live_high_water = std::max(pool.live_high_water, pool.usage.live_bytes);
    // Inference only: a training step re-runs the same allocation sequence every iteration and
    // must keep hitting the cache (trimming there would re-allocate, and re-fault, big buffers).
    if (pool.footprint_bound && !GradEnabled()) TrimToHighWater(pool, &to_free);
    pool.usage.live_bytes -= static_cast<int64_t>(size);
    NoteLive(pool, static_cast<int64_t>(size));
  }
  for (void* p : to_free) std::free(p);
  void* data = std::aligned_alloc(kAlignment, size);
  if (data == nullptr) {
    std::lock_guard<std::mutex> lock(GetPool().mutex);
    pool.usage.live_bytes -= static_cast<int64_t>(size);
    throw std::bad_alloc();
  }
  return data;
}

void PoolRelease(void* data, size_t bytes) {
  if (data == nullptr) return;
  const size_t size = SizeClass(bytes);
  Pool& pool = GetPool();
  {
    std::lock_guard<std::mutex> lock(pool.mutex);
    pool.usage.live_bytes -= static_cast<int64_t>(size);
    if (static_cast<size_t>(pool.usage.cached_bytes) + size <= kMaxCachedBytes) {
      pool.free_lists[size].push_back(data);
      pool.usage.cached_bytes += static_cast<int64_t>(size);
      pool.stats.cached_bytes = pool.usage.cached_bytes;
      return;
    }
  }
  std::free(data);
}

BufferPoolStats GetBufferPoolStats() {
  Pool& pool = GetPool();
  std::lock_guard<std::mutex> lock(pool.mutex);
  return pool.stats;
}

PoolUsage GetPoolUsage() {
  Pool& pool = GetPool();
  std::lock_guard<std::mutex> lock(pool.mutex);
  return pool.usage;
}

void ResetPoolPeaks() {
  Pool& pool = GetPool();
  std::lock_guard<std::mutex> lock(pool.mutex);
  pool.usage.peak_live_bytes = pool.usage.live_bytes;
  pool.usage.peak_total_bytes = pool.usage.live_bytes + pool.usage.cached_bytes;
  pool.live_high_water = pool.usage.live_bytes;
}

void SetPoolFootprintBound(bool on) {
  Pool& pool = GetPool();
  std::lock_guard<std::mutex> lock(pool.mutex);
  pool.footprint_bound = on;
}

void ClearBufferPool() {
  Pool& pool = GetPool();
  std::lock_guard<std::mutex> lock(pool.mutex);
  for (auto& [size, list] : pool.free_lists) {
    for (void* data : list) std::free(data);
    list.clear();
  }
  pool.usage.cached_bytes = 0;
  pool.stats.cached_bytes = 0;
}

}  // namespace stereo::nn
