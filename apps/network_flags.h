// Flags shared by the commands that build a network directly (bench-nn --model, complexity).
#pragma once

#include <string>

#include "stereo/nn/stages/lac_gwcnet_stage.h"

namespace stereo::cli {

// "WxH" -> width, height (each >= 16); throws UsageError naming `flag`.
void ParseSizeFlag(const std::string& text, const std::string& flag, int* width, int* height);
// The options of the one network stage in `spec_text` (a preset or a text spec such as
// "lac_gwcnet(refine=dsr)"); throws UsageError naming `flag` for anything else.
nn::LacGwcNetStageOptions NetworkStageOptions(const std::string& spec_text, const std::string& flag);

}  // namespace stereo::cli
