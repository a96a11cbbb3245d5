// The one recycling allocator behind every big buffer: cost volumes (stereo::core) and tensor
// storage (stereo::nn) draw from the same cache and the same memory budget.
//
// Why recycle: fresh pages are zeroed by the kernel on first touch (~20 % of the CPU time of a
// KITTI census > sgm > wta frame), recycled ones are not, and a training step repeats the same
// allocation sequence every iteration. Why one allocator: a learned stage holds volumes and
// activations at once, and `--max-memory` must see both.
//
// Rules.
//  - Buffers are 64-byte aligned. Below 1 MiB requests are rounded to a size class (multiples of
//    64 bytes up to 4 KiB, then powers of two split into quarters: < 25 % waste) and reuse only
//    their own class; from 1 MiB they are rounded to 64 bytes and take the smallest cached buffer
//    that fits with less than a quarter of the request to spare (best fit), so a volume of a
//    similar size reuses the pages of the last one but a small activation never pins a big one.
//  - Cache limit: released buffers are kept while the cached bytes stay within the limit
//    (default kDefaultBufferCacheLimit); the largest cached ones are freed to make room, and a
//    buffer larger than the limit is freed at once.
//  - Footprint bound: a request from a non-repeating caller (an inference pass; see
//    AcquireBuffer's `may_trim_cache`) that no cached buffer serves first frees cached buffers,
//    largest first, until live + cached bytes fit the high-water mark of live bytes since the
//    last ResetBufferPeaks, so dead activations cannot pile up beside the live ones.
//  - Budgets: while a ScopedMemoryBudget lives, a request that would take the bytes live in the
//    allocator above the level at the scope's start plus its max_bytes throws ResourceError
//    naming the needed and the allowed bytes, before any memory is touched.
// Thread-safe; the settings of ScopedMemoryBudget apply to requests from every thread (a worker
// of ParallelFor allocates for the stage that started it).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace stereo {

constexpr size_t kDefaultBufferCacheLimit = size_t{1} << 30;  // 1 GiB

// A buffer of at least `bytes`, 64-byte aligned; *capacity receives its real size (pass it back
// to ReleaseBuffer). `may_trim_cache`: the caller does not repeat this allocation pattern (no
// autograd tape), so the footprint bound may free cached buffers. Returns nullptr when the
// system is out of memory (after freeing the cache and trying once more); throws ResourceError
// when an active ScopedMemoryBudget would be exceeded.
void* AcquireBuffer(size_t bytes, size_t* capacity, bool may_trim_cache = false);
// Gives a buffer back (kept for reuse under the rules above). nullptr is ignored.
void ReleaseBuffer(void* data, size_t capacity);

// Byte counters (capacities) and event counts, for tests, benchmarks and `stereo bench`.
struct BufferUsage {
  int64_t live_bytes = 0;        // handed out, not yet released
  int64_t cached_bytes = 0;      // held for reuse
  int64_t peak_live_bytes = 0;   // max of live_bytes since the last ResetBufferPeaks
  int64_t peak_total_bytes = 0;  // max of live_bytes + cached_bytes since the last ResetBufferPeaks
  int64_t allocations = 0;       // buffers obtained from the system
  int64_t reuses = 0;            // requests served from the cache
};
BufferUsage GetBufferUsage();
// Restarts both peaks, and the live high-water mark of the footprint bound, at the current values.
void ResetBufferPeaks();
// Frees every cached buffer (limit unchanged).
void ReleaseCachedBuffers();
// Sets the cache limit in bytes (0 disables reuse) and frees what exceeds it.
void SetBufferCacheLimit(size_t bytes);

// What a ScopedMemoryBudget enforces.
struct MemoryBudgetOptions {
  // Bytes the scope may hold live in the allocator beyond what was live when it opened; 0 = no
  // limit. The CLI's --max-memory (Context::max_memory_bytes).
  size_t max_bytes = 0;
  // Names the work in the error message, e.g. "lac_gwcnet activations at 1242x375".
  std::string what = "buffers";
  // false: no footprint bound while the scope lives, every released buffer is cached up to the
  // cache limit (the behaviour before the bound; `stereo bench-nn --memory` shows both).
  bool bound_cache_to_live_peak = true;
  bool IsValid(std::string* error) const;
};

// Opens a budget for the work done while it lives; scopes nest (every open budget is checked,
// the innermost sets bound_cache_to_live_peak). Not copyable. Throws InvalidArgument for
// options that are not IsValid.
class ScopedMemoryBudget {
 public:
  explicit ScopedMemoryBudget(const MemoryBudgetOptions& options);
  ~ScopedMemoryBudget();
  ScopedMemoryBudget(const ScopedMemoryBudget&) = delete;
  ScopedMemoryBudget& operator=(const ScopedMemoryBudget&) = delete;

 private:
  uint64_t id_;
};

}  // namespace stereo
