// What the SIMD kernel files share besides the dispatch (stereo/base/simd.h): a guard for a false
// GCC warning and the lane masks of a vector's tail. Preprocessor and inline code only, so that the
// lowest layer (stereo::base, used by the CNN kernels too) can carry it.
#pragma once

// GCC 12 warns (-Wmaybe-uninitialized, -Wuninitialized) that AVX-512 intrinsics read an unset
// operand where their definitions start from _mm512_undefined_*(): masked operations' pass-through
// operand, the 512 -> 256-bit extracts and casts, some shifts, shuffles and down-converts (GCC bug
// 105593). Nothing reads an undefined lane. A kernel file wraps its intrinsics in
// STEREO_IGNORE_GCC105593_BEGIN ... STEREO_IGNORE_GCC105593_END; the warning follows inlined
// templates, so a header's guard must enclose the code that is inlined, not only its call sites.
#if defined(__GNUC__)
#define STEREO_IGNORE_GCC105593_BEGIN                                 \
  _Pragma("GCC diagnostic push")                                      \
  _Pragma("GCC diagnostic ignored \"-Wmaybe-uninitialized\"")         \
  _Pragma("GCC diagnostic ignored \"-Wuninitialized\"")
#define STEREO_IGNORE_GCC105593_END _Pragma("GCC diagnostic pop")
#else
#define STEREO_IGNORE_GCC105593_BEGIN
#define STEREO_IGNORE_GCC105593_END
#endif

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

namespace stereo::simd {

// Lanes [0, n) of a 16-lane vector: none for n <= 0, all for n >= 16 (a tail of n elements).
inline __mmask16 FirstLanes16(int n) {
  if (n <= 0) return 0;
  return n >= 16 ? static_cast<__mmask16>(0xFFFF) : static_cast<__mmask16>((1u << n) - 1);
}

// Lanes [0, n) of a 32-lane vector: none for n <= 0, all for n >= 32.
inline __mmask32 FirstLanes32(int n) {
  if (n <= 0) return 0;
  return n >= 32 ? ~__mmask32{0} : (__mmask32{1} << n) - 1;
}

}  // namespace stereo::simd
#endif
