// Fuzz target: KITTI 16-bit PNG disparity and generic image reading via OpenCV's decoders.
#include "fuzz_input_file.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = stereo::fuzz::WriteFuzzInput(data, size, ".png");
  try {
    const stereo::DisparityMap d = stereo::io::ReadKittiDisparity(path);
    if (d.values.type() != CV_32FC1) std::abort();
  } catch (const stereo::Error&) {
  }
  try {
    const stereo::Image image = stereo::io::ReadImage(path);
    if (image.pixels.depth() != CV_32F) std::abort();
  } catch (const stereo::Error&) {
  }
  return 0;
}
