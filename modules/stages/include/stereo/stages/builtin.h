// Every stage and preset shipped with the toolkit, registered in one call.
//
//   stereo::RegisterBuiltinStages();
//   stereo::Pipeline p = stereo::BuildPipeline(stereo::ResolvePipelineSpec("sgm"),
//                                              stereo::StageRegistry::Global());
//
// The stereo::stages target links the stage modules (census, costs, baselines, lsp_cost,
// aggregation, refine) and the networks' stages (nn_stages). A preset whose spec does not build (a
// definition error) is not registered but listed by UnavailablePresets().
#pragma once

#include <string>
#include <vector>

namespace stereo {

// Registers every built-in module's stages into StageRegistry::Global() and the presets into
// PresetRegistry::Global(). Idempotent and thread-safe.
void RegisterBuiltinStages();

// The modules whose stages RegisterBuiltinStages() registered, in registration order, as each
// named itself (StageRegistry::BeginModule), e.g. {"census", "costs", "baselines", ...}.
std::vector<std::string> BuiltinModules();

// Presets known to the toolkit but not registered because their spec does not build.
struct UnavailablePreset {
  std::string name, spec, reason;
};
std::vector<UnavailablePreset> UnavailablePresets();

// The pipeline used when none is given: "sgm" when registered, else "sad". Throws
// InvalidArgument when neither is available.
std::string DefaultPresetName();

}  // namespace stereo
