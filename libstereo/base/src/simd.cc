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

SimdLevel SimdCap() {
  static const SimdLevel cap = [] {
    const char* env = std::getenv("STEREO_SIMD");
    if (env == nullptr || *env == '\0') return SimdLevel::kAvx512;
    const std::string value = env;
    if (value == "scalar") return SimdLevel::kScalar;
    if (value == "avx2") return SimdLevel::kAvx2;
    if (value == "avx512") return SimdLevel::kAvx512;
    throw InvalidArgument("STEREO_SIMD='" + value + "': expected scalar, avx2 or avx512");
  }();
  return cap;
}

SimdLevel ActiveSimd() {
  static const SimdLevel level = [] {
    const SimdLevel detected = DetectedSimd(), cap = SimdCap();
    return static_cast<int>(cap) < static_cast<int>(detected) ? cap : detected;
  }();
  return level;
}

bool UseAvx512Vbmi() {
  static const bool use = [] {
    if (ActiveSimd() != SimdLevel::kAvx512) return false;
#if defined(__x86_64__) || defined(__i386__)
    const char* off = std::getenv("STEREO_NO_VBMI");
    const bool switched_off = off != nullptr && *off != '\0' && std::string(off) != "0";
    return __builtin_cpu_supports("avx512vbmi") && !switched_off;
#else
    return false;
#endif
  }();
  return use;
}

}  // namespace stereo
