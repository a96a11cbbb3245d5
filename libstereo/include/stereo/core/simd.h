// Which instruction set the kernels use: detected once from the CPU (cpuid), capped by the
// STEREO_SIMD environment variable (scalar | avx2 | avx512) so that tests and benchmarks can
// force a slower path. A kernel takes the widest path that is <= ActiveSimd() and that its
// translation unit compiled in; results never depend on the path (every path is tested
// against the scalar reference).
//   avx2   = AVX2 + FMA + BMI2 + POPCNT (Haswell, Zen 1 and later)
//   avx512 = avx2 + AVX-512 F/BW/DQ/VL + VPOPCNTDQ (Ice Lake, Zen 4 and later)
#pragma once

namespace stereo {

enum class SimdLevel { kScalar = 0, kAvx2 = 1, kAvx512 = 2 };

const char* SimdLevelName(SimdLevel level);  // "scalar", "avx2", "avx512"
// What this CPU supports.
SimdLevel DetectedSimd();
// DetectedSimd() capped by STEREO_SIMD (read once, at the first call). An unknown value throws
// InvalidArgument naming it and the accepted values; a level above the CPU's is capped to it.
SimdLevel ActiveSimd();

}  // namespace stereo
