// Fuzz target: the PFM reader must either return a well-formed matrix or throw stereo::Error.
#include "fuzz_input_file.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = stereo::fuzz::WriteFuzzInput(data, size, ".pfm");
  try {
    const cv::Mat m = stereo::io::ReadPfm(path);
    if (m.empty() || (m.type() != CV_32FC1 && m.type() != CV_32FC3)) std::abort();
    const stereo::DisparityMap d = stereo::io::ReadDisparity(path);
    if (d.values.size() != m.size()) std::abort();
  } catch (const stereo::Error&) {
  }
  return 0;
}
