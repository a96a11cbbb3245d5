#include "stereo/core/cost_volume.h"

#include <cstdlib>
#include <cstring>
#include <limits>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"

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

void CostVolume::FreeAligned::operator()(unsigned char* p) const { ReleaseBuffer(p, capacity); }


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
  cost_bound_ = other.cost_bound_;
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
    buffer_.reset();  // the too-small buffer goes back to the cache for other volumes
    capacity_bytes_ = 0;
    size_t capacity = 0;
    auto* p = static_cast<unsigned char*>(AcquireBuffer(bytes, &capacity));
    if (p == nullptr) {
      throw ResourceError("CostVolume: cannot allocate " + std::to_string(bytes) + " bytes");
    }
    buffer_ = std::unique_ptr<unsigned char[], FreeAligned>(p, FreeAligned{capacity});
    capacity_bytes_ = capacity;
  }
  width_ = width;
  height_ = height;
  min_disparity_ = min_disparity;
  num_disparities_ = num_disparities;
  type_ = type;
  polarity_ = polarity;
  cost_bound_ = 0.0;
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
