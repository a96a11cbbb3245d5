#include "network_flags.h"

#include "flags.h"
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

NetworkSpec ParseNetworkSpec(const std::string& spec_text, const std::string& flag) {
  RegisterBuiltinStages();
  const PipelineSpec spec = ResolvePipelineSpec(spec_text);
  const std::string name = spec.stages.size() == 1 ? spec.stages[0].name : "";
  if (name != "lac_gwcnet" && name != "ganet_deep" && name != "lac_ganet") {
    throw UsageError(flag + ": expected one network stage (lac_gwcnet, ganet_deep or lac_ganet, e.g. "
                            "'lac_gwcnet(refine=dsr)'), got '" + spec_text + "'");
  }
  NetworkSpec network{name, spec.stages[0].options};
  // Validate now, so that a bad option is reported before anything is built.
  if (network.is_ganet()) (void)network.GanetOptions();
  else (void)network.LacGwcNetOptions();
  return network;
}

nn::LacGwcNetStageOptions NetworkSpec::LacGwcNetOptions() const {
  return StageRegistry::BuildOptions<nn::LacGwcNetStageOptions>(stage, options);
}

nn::GanetStageOptions NetworkSpec::GanetOptions() const {
  if (stage == "lac_ganet") return StageRegistry::BuildOptions<nn::LacGanetStageOptions>(stage, options);
  return StageRegistry::BuildOptions<nn::GanetDeepStageOptions>(stage, options);
}

}  // namespace stereo::cli
