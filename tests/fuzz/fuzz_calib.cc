// Fuzz target: Middlebury / ETH3D calib.txt parsing.
#include "fuzz_input_file.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = stereo::fuzz::WriteFuzzInput(data, size, ".txt");
  try {
    const stereo::io::MiddleburyCalib calib = stereo::io::ReadMiddleburyCalib(path);
    (void)calib;
  } catch (const stereo::Error&) {
  }
  return 0;
}
