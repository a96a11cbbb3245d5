#include "stereo/core/cost_volume.h"

#include <cstdlib>
#include <cstring>
#include <limits>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "stereo/core/error.h"

namespace stereo {

const char* CostTypeName(CostType type) {
  switch (type) {
    case CostType::kU8: return "uint8";
    case CostType::kU16: return "uint16";
    case CostType::kF32: return "float32";
  }
  return "?";
}

size_t CostTypeSize(CostType type) {
  switch (type) {
    case CostType::kU8: return 1;
    case CostType::kU16: return 2;
    case CostType::kF32: return 4;
  }
  return 0;
}

void CostVolume::FreeAligned::operator()(unsigned char* p) const { std::free(p); }

namespace {

// Asks the kernel to back a fresh big buffer with transparent huge pages. A new 60-120 MB volume
// otherwise costs ~15k-30k 4 KiB page faults, measured at ~10-15% of the CPU time of
// census > sgm > wta on the build machine (THP in "madvise" mode). Advice only: contents are
// unaffected and failure (or no THP support) is harmless.
void AdviseHugePages(void* data, size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t kPage = 4096;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + kPage - 1) & ~(kPage - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kPage - 1);
  if (end > begin + (uintptr_t{2} << 20)) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

}  // namespace

CostVolume::CostVolume(int width, int height, int min_disparity, int num_disparities,
                       CostType type, Polarity polarity) {
  Reset(width, height, min_disparity, num_disparities, type, polarity);
}

CostVolume::CostVolume(const CostVolume& other) { *this = other; }

CostVolume& CostVolume::operator=(const CostVolume& other) {
  if (this == &other) return *this;
  if (other.empty()) {
    width_ = height_ = num_disparities_ = 0;
    return *this;
  }
  Reset(other.width_, other.height_, other.min_disparity_, other.num_disparities_, other.type_,
        other.polarity_);
  std::memcpy(buffer_.get(), other.buffer_.get(), size_bytes());
  return *this;
}

void CostVolume::Reset(int width, int height, int min_disparity, int num_disparities,
                       CostType type, Polarity polarity) {
  if (width <= 0 || height <= 0 || num_disparities <= 0) {
    throw InvalidArgument("CostVolume: sizes must be positive, got " + std::to_string(width) +
                          "x" + std::to_string(height) + "x" + std::to_string(num_disparities));
  }
  const size_t bytes = static_cast<size_t>(width) * height * num_disparities * CostTypeSize(type);
  if (bytes > capacity_bytes_) {
    const size_t rounded = (bytes + 63) / 64 * 64;  // aligned_alloc needs a multiple of 64
    auto* p = static_cast<unsigned char*>(std::aligned_alloc(64, rounded));
    if (p == nullptr) {
      throw ResourceError("CostVolume: cannot allocate " + std::to_string(bytes) + " bytes");
    }
    AdviseHugePages(p, rounded);  // before the first write, so the first touch gets huge pages
    buffer_.reset(p);
    capacity_bytes_ = rounded;
  }
  width_ = width;
  height_ = height;
  min_disparity_ = min_disparity;
  num_disparities_ = num_disparities;
  type_ = type;
  polarity_ = polarity;
}

double CostVolume::WorstValue() const {
  const bool cost = polarity_ == Polarity::kCost;
  switch (type_) {
    case CostType::kU8: return cost ? 255.0 : 0.0;
    case CostType::kU16: return cost ? 65535.0 : 0.0;
    case CostType::kF32:
      return cost ? std::numeric_limits<float>::max() : std::numeric_limits<float>::lowest();
  }
  return 0.0;
}

void CostVolume::Fill(double value) {
  const size_t n = num_elements();
  switch (type_) {
    case CostType::kU8: std::memset(buffer_.get(), static_cast<uint8_t>(value), n); break;
    case CostType::kU16: {
      auto* p = data<uint16_t>();
      for (size_t i = 0; i < n; ++i) p[i] = static_cast<uint16_t>(value);
      break;
    }
    case CostType::kF32: {
      auto* p = data<float>();
      for (size_t i = 0; i < n; ++i) p[i] = static_cast<float>(value);
      break;
    }
  }
}

double CostVolume::Get(int y, int x, int k) const {
  switch (type_) {
    case CostType::kU8: return at<uint8_t>(y, x, k);
    case CostType::kU16: return at<uint16_t>(y, x, k);
    case CostType::kF32: return at<float>(y, x, k);
  }
  return 0.0;
}

void CostVolume::ThrowTypeMismatch(CostType wanted) const {
  throw InvalidArgument(std::string("CostVolume holds ") + CostTypeName(type_) +
                        " elements, accessed as " + CostTypeName(wanted));
}

}  // namespace stereo
