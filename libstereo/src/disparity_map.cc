#include "stereo/core/disparity_map.h"

namespace stereo {

double DisparityMap::Density() const {
  if (values.empty()) return 0.0;
  size_t valid = 0;
  for (int y = 0; y < values.rows; ++y) {
    const float* row = values.ptr<float>(y);
    for (int x = 0; x < values.cols; ++x) valid += IsValid(row[x]) ? 1 : 0;
  }
  return static_cast<double>(valid) / (static_cast<double>(values.rows) * values.cols);
}

}  // namespace stereo
