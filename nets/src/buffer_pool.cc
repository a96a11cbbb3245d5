#include "buffer_pool.h"

#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <vector>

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

}  // namespace

void* PoolAllocate(size_t bytes) {
  const size_t size = SizeClass(bytes);
  Pool& pool = GetPool();
  {
    std::lock_guard<std::mutex> lock(pool.mutex);
    auto it = pool.free_lists.find(size);
    if (it != pool.free_lists.end() && !it->second.empty()) {
      void* data = it->second.back();
      it->second.pop_back();
      pool.stats.reuses++;
      pool.stats.cached_bytes -= static_cast<int64_t>(size);
      return data;
    }
    pool.stats.allocations++;
  }
  void* data = std::aligned_alloc(kAlignment, size);
  if (data == nullptr) throw std::bad_alloc();
  return data;
}

void PoolRelease(void* data, size_t bytes) {
  if (data == nullptr) return;
  const size_t size = SizeClass(bytes);
  Pool& pool = GetPool();
  {
    std::lock_guard<std::mutex> lock(pool.mutex);
    if (static_cast<size_t>(pool.stats.cached_bytes) + size <= kMaxCachedBytes) {
      pool.free_lists[size].push_back(data);
      pool.stats.cached_bytes += static_cast<int64_t>(size);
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

void ClearBufferPool() {
  Pool& pool = GetPool();
  std::lock_guard<std::mutex> lock(pool.mutex);
  for (auto& [size, list] : pool.free_lists) {
    for (void* data : list) std::free(data);
    list.clear();
  }
  pool.stats.cached_bytes = 0;
}

}  // namespace stereo::nn
