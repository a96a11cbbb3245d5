// CostVolume: the matching cost (or similarity) of every pixel at every candidate disparity.
//
// Layout: H x W x D, disparity innermost and contiguous ("pixel-major"):
//     element(y, x, k) = data[(y * width + x) * num_disparities + k],   disparity = min_disparity + k
// That is the order SGM and WTA walk (a pixel's whole cost curve in a few SIMD registers, paths
// along rows or columns touching whole curves). Conceptually it is the D x H x W volume of the
// literature; only the memory order differs. The buffer start is 64-byte aligned.
//
// Costs that cannot be computed (x - d outside the right image) hold the type's "worst" value,
// see WorstValue(): max for kCost polarity, lowest for kSimilarity. Stages never see garbage.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace stereo {

enum class CostType { kU8, kU16, kF32 };
enum class Polarity {
  kCost,        // lower is better (SAD, Census Hamming distance, SGM sums)
  kSimilarity,  // higher is better (correlation, probabilities, log-likelihoods)
};

const char* CostTypeName(CostType type);
size_t CostTypeSize(CostType type);

template <typename T> struct CostTypeOf;
template <> struct CostTypeOf<uint8_t> { static constexpr CostType value = CostType::kU8; };
template <> struct CostTypeOf<uint16_t> { static constexpr CostType value = CostType::kU16; };
template <> struct CostTypeOf<float> { static constexpr CostType value = CostType::kF32; };

class CostVolume {
 public:
  CostVolume() = default;
  CostVolume(int width, int height, int min_disparity, int num_disparities, CostType type,
             Polarity polarity);
  CostVolume(const CostVolume& other);
  CostVolume& operator=(const CostVolume& other);
  CostVolume(CostVolume&&) noexcept = default;
  CostVolume& operator=(CostVolume&&) noexcept = default;

  // Re-shapes the volume, reusing the buffer when it is large enough (no allocation then; else
  // a recycled buffer, see "Buffer reuse" below).
  // Contents are unspecified afterwards. Throws InvalidArgument for non-positive sizes.
  void Reset(int width, int height, int min_disparity, int num_disparities, CostType type,
             Polarity polarity);
  // Sets every element to `value` (converted to the element type).
  void Fill(double value);

  int width() const { return width_; }
  int height() const { return height_; }
  int min_disparity() const { return min_disparity_; }
  int num_disparities() const { return num_disparities_; }
  int max_disparity() const { return min_disparity_ + num_disparities_; }  // exclusive
  CostType type() const { return type_; }
  Polarity polarity() const { return polarity_; }
  bool empty() const { return num_elements() == 0; }
  size_t num_elements() const {
    return static_cast<size_t>(width_) * height_ * num_disparities_;
  }
  size_t size_bytes() const { return num_elements() * CostTypeSize(type_); }
  // "worst" value for this type and polarity (see the file comment).
  double WorstValue() const;
  // Upper bound on every computable (non-worst) element, declared by a producer that knows one
  // (census: the number of descriptor bits); 0 = none declared. Consumers may use it instead of
  // scanning the volume (SGM picks its path-cost width from it). Reset() clears it.
  double cost_bound() const { return cost_bound_; }
  void set_cost_bound(double bound) { cost_bound_ = bound; }

  // Typed access; T must match type() (checked, throws InvalidArgument).
  template <typename T> T* data() { CheckType(CostTypeOf<T>::value); return reinterpret_cast<T*>(buffer_.get()); }
  template <typename T> const T* data() const { CheckType(CostTypeOf<T>::value); return reinterpret_cast<const T*>(buffer_.get()); }
  // The D contiguous values of pixel (x, y).
  template <typename T> T* pixel(int y, int x) { return data<T>() + (static_cast<size_t>(y) * width_ + x) * num_disparities_; }
  template <typename T> const T* pixel(int y, int x) const { return data<T>() + (static_cast<size_t>(y) * width_ + x) * num_disparities_; }
  // Element access by disparity *index* k (disparity = min_disparity + k).
  template <typename T> T& at(int y, int x, int k) { return pixel<T>(y, x)[k]; }
  template <typename T> const T& at(int y, int x, int k) const { return pixel<T>(y, x)[k]; }
  // Element as double regardless of type (slow; for tests, tools and generic code).
  double Get(int y, int x, int k) const;
  void* raw() { return buffer_.get(); }
  const void* raw() const { return buffer_.get(); }

 private:
  // Inline so that hot loops calling data<T>()/pixel<T>() pay one compare, not a call.
  void CheckType(CostType wanted) const {
    if (wanted != type_) ThrowTypeMismatch(wanted);
  }
  [[noreturn]] void ThrowTypeMismatch(CostType wanted) const;
  struct FreeAligned {
    FreeAligned() noexcept : capacity(0) {}
    explicit FreeAligned(size_t bytes) noexcept : capacity(bytes) {}
    size_t capacity;  // bytes, for the buffer cache
    void operator()(unsigned char* p) const;
  };

  std::unique_ptr<unsigned char[], FreeAligned> buffer_;
  size_t capacity_bytes_ = 0;
  int width_ = 0, height_ = 0, min_disparity_ = 0, num_disparities_ = 0;
  CostType type_ = CostType::kF32;
  Polarity polarity_ = Polarity::kCost;
  double cost_bound_ = 0.0;
};

// Buffer reuse: volume buffers come from the toolkit's one recycling allocator
// (stereo/base/buffer_allocator.h, shared with tensor storage): freed buffers of 1 MiB and more
// are handed (best fit) to the next volume that needs one, because fresh pages cost the kernel a
// zeroing pass on first touch (~20 % of the CPU time of a KITTI census > sgm > wta frame).

}  // namespace stereo
