// Streaming (non-temporal) stores for large float32 elementwise outputs.
//
// Why: an output that does not fit in the last-level cache is otherwise read from DRAM before it
// is overwritten (write-allocate), a third more traffic for a two-operand op and half more for a
// one-operand op. On this project's Zen 1 box (8 MiB L3) a 50 MB relu took 7.9 ms with plain
// stores and 5.0 ms with streaming ones. Smaller outputs keep plain stores: the next op will
// find them in cache.
//
// The vector bodies compute exactly what the scalar bodies compute (IEEE add/sub/mul/div, and
// selects), so which path runs never changes a result.
#pragma once

#include <cstdint>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif

namespace stereo::nn::detail {

// Outputs of at least this many bytes are streamed (half the L3: with at least one input of the
// same size the pass cannot stay in cache).
inline constexpr int64_t kStreamMinBytes = int64_t{4} << 20;

#if defined(__AVX2__) && defined(__FMA__)
inline constexpr bool kHaveStreamingStores = true;

// out[i] = vec(i) for 8 lanes at a time (i a multiple of 8 from the first aligned element),
// scalar(i) at the unaligned head and the tail. Fences its stores, so the data is visible to
// other threads when this returns (ParallelFor's join then orders it for the caller); callers
// that stream many short rows pass fence = false and call StreamFence() once at the end.
template <typename Vec, typename Scalar>
inline void MapStreamed(float* out, int64_t n, Vec vec, Scalar scalar, bool fence = true) {
  int64_t i = 0;
  while (i < n && (reinterpret_cast<uintptr_t>(out + i) & 31) != 0) {
    out[i] = scalar(i);
    ++i;
  }
  for (; i + 8 <= n; i += 8) _mm256_stream_ps(out + i, vec(i));
  for (; i < n; ++i) out[i] = scalar(i);
  if (fence) _mm_sfence();
}
inline void StreamFence() { _mm_sfence(); }

// The same map, streamed or with plain stores.
template <typename Vec, typename Scalar>
inline void MapFloats(float* out, int64_t n, bool stream, Vec vec, Scalar scalar) {
  if (stream) {
    MapStreamed(out, n, vec, scalar);
    return;
  }
  int64_t i = 0;
  for (; i + 8 <= n; i += 8) _mm256_storeu_ps(out + i, vec(i));
  for (; i < n; ++i) out[i] = scalar(i);
}
#else
inline constexpr bool kHaveStreamingStores = false;
inline void StreamFence() {}
#endif

}  // namespace stereo::nn::detail
