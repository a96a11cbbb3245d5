// --weights: fills the `weights` option of the one learned stage of a spec.
#include <string>

#include "stereo/base/error.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"

namespace stereo {

namespace {
bool IsLearned(const StageSpec& stage, const StageRegistry& registry) {
  const StageInfo* info = registry.Find(stage.name);
  if (info == nullptr) return false;  // BuildPipeline reports unknown stages with a caret
  for (const OptionInfo& option : info->options) {
    if (option.key == "weights") return true;
  }
  return false;
}
}  // namespace

int CountLearnedStages(const PipelineSpec& spec, const StageRegistry& registry) {
  int n = 0;
  for (const StageSpec& stage : spec.stages) n += IsLearned(stage, registry);
  return n;
}

PipelineSpec ApplyWeightsOption(PipelineSpec spec, const std::string& weights, const StageRegistry& registry) {
  if (weights.empty()) return spec;
  std::vector<StageSpec*> learned;
  for (StageSpec& stage : spec.stages) {
    if (IsLearned(stage, registry)) learned.push_back(&stage);
  }
  if (learned.empty()) {
    throw InvalidArgument("a weights file was given but pipeline '" + spec.ToString() +
                          "' has no learned stage (stages with a 'weights' option, e.g. lac_gwcnet)");
  }
  if (learned.size() > 1) {
    throw InvalidArgument("a weights file was given but pipeline '" + spec.ToString() + "' has " +
                          std::to_string(learned.size()) +
                          " learned stages; give each its own file with weights=FILE in the spec");
  }
  StageSpec& stage = *learned.front();
  for (size_t i = 0; i < stage.options.size(); ++i) {
    if (stage.options[i].first != "weights") continue;
    if (stage.options[i].second != weights) {
      throw InvalidArgument("stage '" + stage.name + "' already has weights=" + stage.options[i].second +
                            " in the spec; a second weights file ('" + weights + "') is ambiguous");
    }
    return spec;
  }
  stage.options.emplace_back("weights", weights);
  stage.key_spans.push_back(stage.name_span);
  stage.value_spans.push_back(stage.name_span);
  return spec;
}

}  // namespace stereo
