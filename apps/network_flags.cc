#include "network_flags.h"

#include "flags.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli {

void ParseSizeFlag(const std::string& text, const std::string& flag, int* width, int* height) {
  const size_t x = text.find('x');
  std::string error;
  if (x == std::string::npos || !ParseIntOption(text.substr(0, x), width, &error) ||
      !ParseIntOption(text.substr(x + 1), height, &error) || *width < 16 || *height < 16) {
    throw UsageError(flag + ": expected WxH with both >= 16, e.g. 512x256, got '" + text + "'");
  }
}

nn::LacGwcNetStageOptions NetworkStageOptions(const std::string& spec_text, const std::string& flag) {
  RegisterBuiltinStages();
  const PipelineSpec spec = ResolvePipelineSpec(spec_text);
  if (spec.stages.size() != 1 || spec.stages[0].name != "lac_gwcnet") {
    throw UsageError(flag + ": expected one network stage such as 'lac_gwcnet(refine=dsr)', got '" + spec_text + "'");
  }
  return StageRegistry::BuildOptions<nn::LacGwcNetStageOptions>("lac_gwcnet", spec.stages[0].options);
}

}  // namespace stereo::cli
