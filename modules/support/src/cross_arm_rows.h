// Private to stereo::support: the image planes and the vector row kernels of ComputeCrossArms
// (cross_arms.cc). The kernels apply the rules of cross_arms.h lane by lane with the scalar
// loop's comparisons (ordered: a NaN colour stops the arm) and its channel maximum, so every
// form gives the same lengths.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/support/cross_arms.h"

namespace stereo::support::arms_internal {

// The vector kernels handle up to this many channels (gray and colour images).
constexpr int kMaxSimdChannels = 3;

// Channel planes of a row-major image, each row padded by kPad floats on both sides so that
// the 16-wide loads of horizontal arms never leave the buffer (a block's steps stop at its
// lanes' largest limit, so loads reach at most 15 pixels beyond the image; those lanes are
// dead). The planes live in `storage`, which a caller keeps between calls: a fresh buffer of
// that size costs page faults on first touch (several MB per colour image).
// After the colour planes come two planes of neighbour distances, the arms' second rule:
// Horizontal(y)[x] = Dc((x, y), (x + 1, y)) and Vertical(y)[x] = Dc((x, y), (x, y + 1)) (Dc as
// in cross_arms.h: channel 0 first, then d = d < e ? e : d per channel, so a NaN of channel 0
// stays, as in the scalar loop), so that an arm step reads its pair's distance instead of
// recomputing it for every arm that crosses the pair. Entries past the last column or row are
// not computed (no arm crosses them).
struct PaddedPlanes {
  static constexpr int kPad = 16;
  int width = 0, height = 0, channels = 0, stride = 0;
  std::vector<float>& data;  // [(c * height + y) * stride + kPad + x], c < channels + 2
  PaddedPlanes(const cv::Mat& pixels, std::vector<float>* storage);
  const float* Row(int c, int y) const {
    return &data[(static_cast<size_t>(c) * height + y) * stride + kPad];
  }
  const float* Horizontal(int y) const { return Row(channels, y); }
  const float* Vertical(int y) const { return Row(channels + 1, y); }
};

// Arms of one image row y (every x) into the four output rows; the image must be at least the
// kernel's lane count wide and hold at most kMaxSimdChannels channels.
using ArmRowFn = void (*)(const PaddedPlanes& planes, int y, const CrossArmOptions& options,
                          int16_t* left, int16_t* right, int16_t* up, int16_t* down);

// 8 pixels per vector (images of width >= 8); null when the build has no x86 SIMD paths. Call
// only when ActiveSimd() is at least avx2.
ArmRowFn ArmRowAvx2(int channels);
// 16 pixels per vector (width >= 16); null as above. Call only when ActiveSimd() is avx512.
ArmRowFn ArmRowAvx512(int channels);

// The same rules on 8-bit planes, for images whose every value is an integer in [0, 255] (8-bit
// sources): then each colour distance is an integer and d < tau is d < Bound(tau), with
// Bound(tau) the number of integers in [0, 255] below tau, so byte compares give the float
// kernels' lengths. 64 pixels per AVX-512 vector: a quarter of the instructions and of the
// bytes the float planes move. Planes as in PaddedPlanes (colour planes, then the horizontal and
// vertical neighbour distances), rows padded by kPad bytes on both sides for the 64-wide loads.
struct BytePlanes {
  static constexpr int kPad = 64;
  int width = 0, height = 0, channels = 0, stride = 0;
  std::vector<uint8_t>& data;  // [(c * height + y) * stride + kPad + x], c < channels + 2
  explicit BytePlanes(std::vector<uint8_t>* storage) : data(*storage) {}
  const uint8_t* Row(int c, int y) const {
    return &data[(static_cast<size_t>(c) * height + y) * stride + kPad];
  }
  const uint8_t* Horizontal(int y) const { return Row(channels, y); }
  const uint8_t* Vertical(int y) const { return Row(channels + 1, y); }
};

// Number of integers d in [0, 255] with d < tau (0..256).
int Bound(float tau);

using ByteArmRowFn = void (*)(const BytePlanes& planes, int y, const CrossArmOptions& options,
                              int16_t* left, int16_t* right, int16_t* up, int16_t* down);
// Fills *planes from a CV_32F image with at most kMaxSimdChannels channels; false (planes
// unusable) when some value is not an integer in [0, 255], or without x86 SIMD paths. Call only
// when ActiveSimd() is avx512.
bool BuildBytePlanesAvx512(const cv::Mat& pixels, BytePlanes* planes);
// 64 pixels per vector (images of width >= 64, at most kMaxSimdChannels channels); null when the
// build has no x86 SIMD paths. Call only when ActiveSimd() is avx512.
ByteArmRowFn ArmRowBytesAvx512(int channels);
// The AVX2 forms (cross_arm_bytes_avx2.cc): the planes by plain loops, 32 pixels per vector
// (width >= 32); false / null as above. Call only when ActiveSimd() is at least avx2.
bool BuildBytePlanesAvx2(const cv::Mat& pixels, BytePlanes* planes);
ByteArmRowFn ArmRowBytesAvx2(int channels);

}  // namespace stereo::support::arms_internal
