// The SIMD level (SimdLevel, ActiveSimd, STEREO_TARGET_AVX2 / _AVX512) is defined in
// stereo::base (stereo/base/simd.h) so that the CNN engine shares it; this name stays for the
// kernel files of stereo::core's modules that include it.
#pragma once

#include "stereo/base/simd.h"
