#include "fma_peak.h"

#include <immintrin.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <ctime>

#include "stereo/base/parallel.h"
#include "stereo/nn/kernels.h"

#include "stereo/base/simd_kernel.h"

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::nn::kernels::internal {
namespace {

// 12 independent accumulators cover the FMA latency (4-5 cycles) times 2 FMA pipes.
constexpr int kChains = 12;

// Twelve named accumulators (not an array: GCC -O2 would keep an array in memory and measure
// load/store throughput instead of the FMA pipes).
__attribute__((target("avx2,fma"))) float FmaChains(int64_t iterations, float seed) {
  __m256 c0 = _mm256_set1_ps(seed), c1 = _mm256_set1_ps(seed + 0.01f), c2 = _mm256_set1_ps(seed + 0.02f);
  __m256 c3 = _mm256_set1_ps(seed + 0.03f), c4 = _mm256_set1_ps(seed + 0.04f), c5 = _mm256_set1_ps(seed + 0.05f);
  __m256 c6 = _mm256_set1_ps(seed + 0.06f), c7 = _mm256_set1_ps(seed + 0.07f), c8 = _mm256_set1_ps(seed + 0.08f);
  __m256 c9 = _mm256_set1_ps(seed + 0.09f), c10 = _mm256_set1_ps(seed + 0.1f), c11 = _mm256_set1_ps(seed + 0.11f);
  const __m256 a = _mm256_set1_ps(0.999999f), b = _mm256_set1_ps(1e-7f);
  for (int64_t it = 0; it < iterations; ++it) {
    c0 = _mm256_fmadd_ps(c0, a, b);
    c1 = _mm256_fmadd_ps(c1, a, b);
    c2 = _mm256_fmadd_ps(c2, a, b);
    c3 = _mm256_fmadd_ps(c3, a, b);
    c4 = _mm256_fmadd_ps(c4, a, b);
    c5 = _mm256_fmadd_ps(c5, a, b);
    c6 = _mm256_fmadd_ps(c6, a, b);
    c7 = _mm256_fmadd_ps(c7, a, b);
    c8 = _mm256_fmadd_ps(c8, a, b);
    c9 = _mm256_fmadd_ps(c9, a, b);
    c10 = _mm256_fmadd_ps(c10, a, b);
    c11 = _mm256_fmadd_ps(c11, a, b);
  }
  __m256 sum = _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(c0, c1), _mm256_add_ps(c2, c3)),
                             _mm256_add_ps(_mm256_add_ps(c4, c5), _mm256_add_ps(c6, c7)));
  sum = _mm256_add_ps(sum, _mm256_add_ps(_mm256_add_ps(c8, c9), _mm256_add_ps(c10, c11)));
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, sum);
  return lanes[0] + lanes[7];
}

// The same with 16-lane FMAs, for CPUs whose GEMMs run AVX-512 (kernels::GemmFmaLanes() == 16).
__attribute__((target("avx512f"))) float FmaChains512(int64_t iterations, float seed) {
  __m512 c0 = _mm512_set1_ps(seed), c1 = _mm512_set1_ps(seed + 0.01f), c2 = _mm512_set1_ps(seed + 0.02f);
  __m512 c3 = _mm512_set1_ps(seed + 0.03f), c4 = _mm512_set1_ps(seed + 0.04f), c5 = _mm512_set1_ps(seed + 0.05f);
  __m512 c6 = _mm512_set1_ps(seed + 0.06f), c7 = _mm512_set1_ps(seed + 0.07f), c8 = _mm512_set1_ps(seed + 0.08f);
  __m512 c9 = _mm512_set1_ps(seed + 0.09f), c10 = _mm512_set1_ps(seed + 0.1f), c11 = _mm512_set1_ps(seed + 0.11f);
  const __m512 a = _mm512_set1_ps(0.999999f), b = _mm512_set1_ps(1e-7f);
  for (int64_t i = 0; i < iterations; ++i) {
    c0 = _mm512_fmadd_ps(c0, a, b);
    c1 = _mm512_fmadd_ps(c1, a, b);
    c2 = _mm512_fmadd_ps(c2, a, b);
    c3 = _mm512_fmadd_ps(c3, a, b);
    c4 = _mm512_fmadd_ps(c4, a, b);
    c5 = _mm512_fmadd_ps(c5, a, b);
    c6 = _mm512_fmadd_ps(c6, a, b);
    c7 = _mm512_fmadd_ps(c7, a, b);
    c8 = _mm512_fmadd_ps(c8, a, b);
    c9 = _mm512_fmadd_ps(c9, a, b);
    c10 = _mm512_fmadd_ps(c10, a, b);
    c11 = _mm512_fmadd_ps(c11, a, b);
  }
  __m512 sum = _mm512_add_ps(_mm512_add_ps(_mm512_add_ps(c0, c1), _mm512_add_ps(c2, c3)),
                             _mm512_add_ps(_mm512_add_ps(c4, c5), _mm512_add_ps(c6, c7)));
  sum = _mm512_add_ps(sum, _mm512_add_ps(_mm512_add_ps(c8, c9), _mm512_add_ps(c10, c11)));
  return _mm512_reduce_add_ps(sum);
}

// The FMA width the conv kernels use decides which loop is the peak.
float FmaChainsAtGemmWidth(int64_t iterations, float seed) {
  return kernels::GemmFmaLanes() == 16 ? FmaChains512(iterations, seed) : FmaChains(iterations, seed);
}

}  // namespace

double ProcessCpuSeconds() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

double MeasureFmaPeakGflops(int threads, double seconds, double* per_cpu_second) {
  if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) return 0.0;
  threads = std::max(1, threads);
  // Calibrate the iteration count on one thread, then run one chunk per thread concurrently.
  int64_t iterations = 1 << 16;
  for (;;) {
    const auto start = std::chrono::steady_clock::now();
    volatile float sink = FmaChainsAtGemmWidth(iterations, 1.0f);
    (void)sink;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (elapsed > seconds / 4 || iterations > (int64_t(1) << 40)) {
      iterations = int64_t(double(iterations) * seconds / std::max(elapsed, 1e-9));
      break;
    }
    iterations *= 4;
  }
  iterations = std::max<int64_t>(iterations, 1024);
  double best = 0.0, best_cpu = 0.0;
  for (int rep = 0; rep < 3; ++rep) {
    float sinks[64] = {};
    const double cpu_start = ProcessCpuSeconds();
    const auto start = std::chrono::steady_clock::now();
    ParallelFor(0, threads, 1, [&](int begin, int end) {
      for (int t = begin; t < end; ++t) sinks[t % 64] = FmaChainsAtGemmWidth(iterations, 1.0f + t);
    });
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double cpu = ProcessCpuSeconds() - cpu_start;
    volatile float sink = sinks[0];
    (void)sink;
    const double flops = double(threads) * double(iterations) * kChains * (kernels::GemmFmaLanes() == 16 ? 16 : 8) * 2;
    best = std::max(best, flops / elapsed * 1e-9);
    best_cpu = std::max(best_cpu, flops / std::max(cpu, 1e-9) * 1e-9);
  }
  if (per_cpu_second) *per_cpu_second = best_cpu;
  return best;
}

}  // namespace stereo::nn::kernels::internal

STEREO_IGNORE_GCC105593_END
