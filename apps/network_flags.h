// Flags shared by the commands that build a network directly (bench-nn --model, complexity).
#pragma once

#include <string>

#include "stereo/core/registry.h"
#include "stereo/nn/stages/ganet_stage.h"
#include "stereo/nn/stages/lac_gwcnet_stage.h"

namespace stereo::cli {

// "WxH" -> width, height (each >= 16); throws UsageError naming `flag`.
void ParseSizeFlag(const std::string& text, const std::string& flag, int* width, int* height);

// The one network stage of a spec: lac_gwcnet, ganet_deep or lac_ganet, with its options.
struct NetworkSpec {
  std::string stage;
  OptionList options;
  bool is_ganet() const { return stage == "ganet_deep" || stage == "lac_ganet"; }
  nn::LacGwcNetStageOptions LacGwcNetOptions() const;  // for stage == "lac_gwcnet"
  nn::GanetStageOptions GanetOptions() const;          // for is_ganet()
};
// Resolves `spec_text` (a preset or a text spec such as "lac_gwcnet(refine=dsr)"); throws
// UsageError naming `flag` for anything but one network stage.
NetworkSpec ParseNetworkSpec(const std::string& spec_text, const std::string& flag);

}  // namespace stereo::cli
