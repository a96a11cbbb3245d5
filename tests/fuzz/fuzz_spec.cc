// Fuzz target: pipeline specs. The first byte picks the form (text, YAML file, JSON file); the
// rest is the spec. Parsing and building against the built-in registry must either succeed or
// throw stereo::Error — never crash, hang or throw anything else.
#include "fuzz_input_file.h"
#include "stereo/base/error.h"
#include "stereo/core/spec.h"
#include "stereo/stages/builtin.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool registered = (stereo::RegisterBuiltinStages(), true);
  (void)registered;
  if (size == 0) return 0;
  const int form = data[0] % 3;
  try {
    stereo::PipelineSpec spec;
    if (form == 0) {
      spec = stereo::ParsePipelineSpec(std::string(reinterpret_cast<const char*>(data + 1), size - 1));
    } else {
      const std::string path = stereo::fuzz::WriteFuzzInput(data + 1, size - 1, form == 1 ? ".yaml" : ".json");
      spec = stereo::LoadPipelineSpecFile(path);
    }
    stereo::Pipeline pipeline = stereo::BuildPipeline(spec, stereo::StageRegistry::Global());
    (void)spec.ToString();
  } catch (const stereo::Error&) {
  }
  return 0;
}
