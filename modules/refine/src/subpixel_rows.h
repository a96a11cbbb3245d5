// Private to subpixel_enhance.cc: one row of SubpixelEnhance on a float volume, 16 pixels per
// step (AVX-512: the three costs by gathers, the parabola in double as the scalar loop computes
// it, so the same bits). The scalar loop in subpixel_enhance.cc is the reference; its tests
// compare both with a naive reference (simd_scalar.* reruns force the scalar loop).
#pragma once

namespace stereo::refine::internal {

// Whether this build carries the AVX-512 row and a volume of num_disparities from
// min_disparity fits it (the range's ends exact in float, a row block's cell offsets in int32).
bool SubpixelRowAvx512Fits(int min_disparity, int num_disparities);

// Refines row[0, width) in place from costs (the row's cells, num_disparities per pixel);
// returns the number of pixels refined. Call only when ActiveSimd() is avx512 and
// SubpixelRowAvx512Fits(min_disparity, num_disparities).
int SubpixelRowAvx512(const float* costs, int width, int num_disparities, int min_disparity, bool lower_is_better,
                      float* row);

}  // namespace stereo::refine::internal
