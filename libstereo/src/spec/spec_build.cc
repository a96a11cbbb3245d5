// From a parsed spec to a validated Pipeline, mapping every failure to the token at fault.
#include <algorithm>

#include "did_you_mean.h"
#include "stereo/core/spec.h"

namespace stereo {
namespace {

// " (did you mean 'x'?)" for the closest candidate within edit distance 2, else "".
std::string DidYouMean(const std::string& word, const std::vector<std::string>& candidates) {
  const std::string best = internal::ClosestName(word, candidates);
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

[[noreturn]] void Fail(const PipelineSpec& spec, const std::string& message, SpecSpan span) {
  throw SpecError(message, spec.text, span, spec.source);
}

}  // namespace

Pipeline BuildPipeline(const PipelineSpec& spec, const StageRegistry& registry) {
  if (spec.stages.empty()) Fail(spec, "pipeline spec has no stages", {0, spec.text.size()});
  Pipeline pipeline;
  for (const StageSpec& stage : spec.stages) {
    const StageInfo* info = registry.Find(stage.name);
    if (info == nullptr) {
      std::vector<std::string> names;
      for (const StageInfo* s : registry.List()) names.push_back(s->name);
      Fail(spec, "unknown stage '" + stage.name + "'" + DidYouMean(stage.name, names) +
               "; `stereo stages` lists them all",
           stage.name_span);
    }
    std::unique_ptr<Stage> created;
    try {
      created = info->create(stage.options);
    } catch (const OptionError& e) {
      const auto it = std::find_if(stage.options.begin(), stage.options.end(),
                                   [&e](const auto& kv) { return kv.first == e.key(); });
      const size_t index = static_cast<size_t>(it - stage.options.begin());
      const bool located = it != stage.options.end() && index < stage.key_spans.size();
      if (e.reason() == OptionError::Reason::kUnknownKey) {
        std::vector<std::string> keys;
        std::string list;
        for (const OptionInfo& o : info->options) {
          keys.push_back(o.key);
          list += (list.empty() ? "" : ", ") + o.key;
        }
        Fail(spec, "unknown option '" + e.key() + "' for stage '" + stage.name + "'" + DidYouMean(e.key(), keys) +
                 " (options: " + (list.empty() ? "none" : list) + ")",
             located ? stage.key_spans[index] : stage.name_span);
      }
      if (e.reason() == OptionError::Reason::kBadValue) {
        Fail(spec, e.what(), located ? stage.value_spans[index] : stage.name_span);
      }
      Fail(spec, e.what(), stage.name_span);
    } catch (const SpecError&) {
      throw;
    } catch (const Error& e) {
      // A stage constructor that rejects its options with a plain error.
      Fail(spec, std::string("stage '") + stage.name + "': " + e.what(), stage.name_span);
    }
    pipeline.Add(std::move(created));
  }
  if (const std::optional<Pipeline::Problem> problem = pipeline.FindProblem()) {
    Fail(spec, problem->message, spec.stages[problem->stage].name_span);
  }
  return pipeline;
}

}  // namespace stereo
