#include "stereo/base/simd.h"

#include <cstdlib>
#include <string>

#include "stereo/base/error.h"

namespace stereo {

const char* SimdLevelName(SimdLevel level) {
  switch (level) {
    case SimdLevel::kScalar: return "scalar";
    case SimdLevel::kAvx2: return "avx2";
    case SimdLevel::kAvx512: return "avx512";
  }
  return "?";
}

SimdLevel DetectedSimd() {
#if defined(__x86_64__) || defined(__i386__)
  static const SimdLevel level = [] {
    __builtin_cpu_init();
    const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
                      __builtin_cpu_supports("bmi2") && __builtin_cpu_supports("popcnt");
    const bool avx512 = avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                        __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl") &&
                        __builtin_cpu_supports("avx512vpopcntdq");
    return avx512 ? SimdLevel::kAvx512 : avx2 ? SimdLevel::kAvx2 : SimdLevel::kScalar;
  }();
  return level;
#else
  return SimdLevel::kScalar;
#endif
}

SimdLevel ActiveSimd() {
  static const SimdLevel level = [] {
    const SimdLevel detected = DetectedSimd();
    const char* env = std::getenv("STEREO_SIMD");
    if (env == nullptr || *env == '\0') return detected;
    const std::string value = env;
    SimdLevel wanted;
    if (value == "scalar") {
      wanted = SimdLevel::kScalar;
    } else if (value == "avx2") {
      wanted = SimdLevel::kAvx2;
    } else if (value == "avx512") {
      wanted = SimdLevel::kAvx512;
    } else {
      throw InvalidArgument("STEREO_SIMD='" + value + "': expected scalar, avx2 or avx512");
    }
    return static_cast<int>(wanted) < static_cast<int>(detected) ? wanted : detected;
  }();
  return level;
}

}  // namespace stereo
