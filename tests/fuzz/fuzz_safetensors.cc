// Fuzz target: the safetensors parser (header length, strict JSON header, offsets, dtypes).
#include <string>

#include "stereo/base/error.h"
#include "stereo/nn/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const auto content = stereo::nn::ParseSafetensors(
        std::string(reinterpret_cast<const char*>(data), size), "fuzz.safetensors");
    // A parsed file must serialise again and parse to the same names.
    const std::string again = stereo::nn::SerializeSafetensors(content.tensors, content.metadata);
    const auto reparsed = stereo::nn::ParseSafetensors(again, "reserialised");
    if (reparsed.tensors.size() != content.tensors.size()) std::abort();
  } catch (const stereo::Error&) {
  }
  return 0;
}
