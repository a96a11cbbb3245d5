// Which instruction set the kernels use: detected once from the CPU (cpuid), capped by the
// STEREO_SIMD environment variable (scalar | avx2 | avx512) so that tests and benchmarks can
// force a slower path. A kernel takes the widest path that is <= ActiveSimd() and that its
// translation unit compiled in; results never depend on the path (every path is tested
// against the scalar reference).
//   avx2   = AVX2 + FMA + BMI2 + POPCNT (Haswell, Zen 1 and later)
//   avx512 = avx2 + AVX-512 F/BW/DQ/VL + VPOPCNTDQ (Ice Lake, Zen 4 and later)
// It lives in stereo::base, the lowest layer, so that the CNN engine (stereo::nn and
// stereo::nn_kernels, which do not link stereo::core) makes its choices from the same one
// reading as the classical stages: STEREO_SIMD=scalar switches off every SIMD kernel of the
// toolkit, and an invalid value fails the same way wherever it is first read.
// stereo/core/simd.h forwards here (the name most kernel files include).
#pragma once

// The SIMD kernels are compiled with function target attributes rather than the build's -march,
// so that a portable build (-DSTEREO_NATIVE=OFF: baseline x86-64) still carries the AVX2 and
// AVX-512 paths and picks one at run time. A kernel function is marked STEREO_TARGET_AVX2 or
// STEREO_TARGET_AVX512 and called only when ActiveSimd() allows it; helpers it calls must be
// plain inline code (inlined into it) or carry the same or a narrower target.
#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#define STEREO_SIMD_X86 1
#define STEREO_TARGET_AVX2 __attribute__((target("avx2,fma,bmi,bmi2,popcnt")))
#define STEREO_TARGET_AVX512 \
  __attribute__((target("avx2,fma,bmi,bmi2,popcnt,avx512f,avx512bw,avx512dq,avx512vl,avx512vpopcntdq")))
#endif

namespace stereo {

enum class SimdLevel { kScalar = 0, kAvx2 = 1, kAvx512 = 2 };

const char* SimdLevelName(SimdLevel level);  // "scalar", "avx2", "avx512"
// What this CPU supports.
SimdLevel DetectedSimd();
// DetectedSimd() capped by STEREO_SIMD (read once, at the first call). An unknown value throws
// InvalidArgument naming it and the accepted values; a level above the CPU's is capped to it.
SimdLevel ActiveSimd();
// STEREO_SIMD's cap alone (avx512 when unset), for kernels that need less than the avx512 level's
// whole set: the CNN engine's AVX-512F GEMM also runs on Skylake-X / Cascade Lake, which lack
// VPOPCNTDQ and so have ActiveSimd() == avx2.
SimdLevel SimdCap();
// AVX-512 VBMI byte permutes (Ice Lake, Zen 4 and later; not Skylake-X) where ActiveSimd() is
// avx512 and STEREO_NO_VBMI is unset, empty or "0" (read once): with STEREO_NO_VBMI=1 the tests run
// the AVX-512BW bodies (SGM sweep, adcensus cost row) on a VBMI machine too.
bool UseAvx512Vbmi();

}  // namespace stereo
