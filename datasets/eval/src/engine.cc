// The scene loop of `stereo eval`: discover, shard, load each scene once, run every pipeline.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>

#include "stereo/base/error.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/eval/eval.h"

namespace stereo::eval {

bool EvalOptions::IsValid(std::string* error) const {
  if (data_roots.empty()) { *error = "no data folder given (--data DIR)"; return false; }
  if (pipelines.empty()) { *error = "no pipeline given"; return false; }
  if (shard_count < 1 || shard_index < 0 || shard_index >= shard_count) {
    *error = "shard " + std::to_string(shard_index) + "/" + std::to_string(shard_count) +
             " is invalid: expected i/n with 0 <= i < n";
    return false;
  }
  std::set<std::string> labels;
  for (const PipelineSpec& p : pipelines) {
    if (!labels.insert(p.name).second) {
      *error = "pipeline '" + p.name + "' is given twice";
      return false;
    }
  }
  if (min_disparity && max_disparity && *max_disparity <= *min_disparity) {
    *error = "disparity range [" + std::to_string(*min_disparity) + ", " + std::to_string(*max_disparity) + ") is empty";
    return false;
  }
  return true;
}

namespace {

std::vector<datasets::SceneRef> DiscoverAll(const EvalOptions& options) {
  std::vector<datasets::SceneRef> scenes;
  std::set<std::string> seen;
  for (const std::string& root : options.data_roots) {
    for (datasets::SceneRef& ref : datasets::DiscoverScenes(root)) {
      if (seen.insert(ref.name).second) scenes.push_back(std::move(ref));
    }
  }
  std::sort(scenes.begin(), scenes.end(),
            [](const datasets::SceneRef& a, const datasets::SceneRef& b) { return a.name < b.name; });
  return scenes;
}

PreviousResults SplitPrevious(const EvalOptions& options, const std::vector<datasets::SceneRef>& scenes) {
  PreviousResults out;
  const EvalRun& previous = options.previous;
  std::map<std::string, std::string> spec_of;  // label -> canonical spec text of this run
  for (const PipelineSpec& p : options.pipelines) spec_of[p.name] = p.ToString();
  std::map<std::string, const datasets::SceneRef*> ref_of;
  for (const datasets::SceneRef& ref : scenes) ref_of[ref.name] = &ref;
  const std::string weights = RunWeightsHash(options);
  // Labels keep their place; a label of this run carries this run's spec text.
  out.usable.pipelines = previous.pipelines;
  out.usable.specs = previous.specs;
  out.usable.specs.resize(previous.pipelines.size());
  for (size_t i = 0; i < previous.pipelines.size(); ++i) {
    const auto it = spec_of.find(previous.pipelines[i]);
    if (it != spec_of.end()) out.usable.specs[i] = it->second;
  }
  out.usable.weights_hash = weights;
  for (const SceneResult& r : previous.results) {
    bool ok = previous.weights_hash == weights;
    const auto spec = spec_of.find(r.pipeline);
    if (ok && spec != spec_of.end()) {
      const auto label = std::find(previous.pipelines.begin(), previous.pipelines.end(), r.pipeline);
      const size_t index = static_cast<size_t>(label - previous.pipelines.begin());
      ok = label != previous.pipelines.end() && index < previous.specs.size() && previous.specs[index] == spec->second;
    }
    const auto ref = ref_of.find(r.scene);
    if (ok && ref != ref_of.end()) {
      // The range this run would search (LoadScene clamps a dataset range to the image width).
      const int min_d = options.min_disparity.value_or(ref->second->min_disparity);
      const int max_d = options.max_disparity ? *options.max_disparity
                                              : std::min(ref->second->max_disparity,
                                                         ref->second->min_disparity + r.width);
      ok = r.min_disparity == min_d && r.max_disparity == max_d;
    }
    if (ok) {
      out.usable.results.push_back(r);
    } else {
      ++out.stale;
    }
  }
  return out;
}

}  // namespace

std::string WeightsHash(const std::string& path) {
  if (path.empty()) return "";
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open weights file '" + path + "'");
  uint64_t hash = 1469598103934665603ull;
  char buffer[1 << 16];
  while (in) {
    in.read(buffer, sizeof(buffer));
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      hash ^= static_cast<unsigned char>(buffer[i]);
      hash *= 1099511628211ull;
    }
  }
  if (in.bad()) throw IoError("cannot read weights file '" + path + "'");
  char text[40];
  std::snprintf(text, sizeof(text), "fnv1a64:%016llx", static_cast<unsigned long long>(hash));
  return text;
}

std::string RunWeightsHash(const EvalOptions& options) {
  std::set<std::string> paths;
  if (!options.weights_path.empty()) paths.insert(options.weights_path);
  for (const PipelineSpec& spec : options.pipelines) {
    for (const StageSpec& stage : spec.stages) {
      for (const auto& [key, value] : stage.options) {
        if (key == "weights" && !value.empty()) paths.insert(value);
      }
    }
  }
  std::string out;
  for (const std::string& path : paths) out += (out.empty() ? "" : ",") + WeightsHash(path);
  return out;
}

PreviousResults CheckPrevious(const EvalOptions& options) {
  return SplitPrevious(options, DiscoverAll(options));
}

EvalRun RunEvaluation(const EvalOptions& options, const ProgressFn& on_result) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("eval: " + error);

  // Build every pipeline first: a bad spec fails before any scene is loaded.
  std::vector<Pipeline> pipelines;
  for (const PipelineSpec& spec : options.pipelines) pipelines.push_back(BuildPipeline(spec, StageRegistry::Global()));

  const std::vector<datasets::SceneRef> scenes = DiscoverAll(options);
  const EvalRun previous = SplitPrevious(options, scenes).usable;
  std::vector<datasets::SceneRef> mine;
  for (size_t i = 0; i < scenes.size(); ++i) {
    if (static_cast<int>(i % options.shard_count) == options.shard_index) mine.push_back(scenes[i]);
  }

  EvalRun run;
  run.weights_hash = RunWeightsHash(options);
  for (const PipelineSpec& spec : options.pipelines) {
    run.pipelines.push_back(spec.name);
    run.specs.push_back(spec.ToString());
  }
  std::set<std::pair<std::string, std::string>> done_before;
  for (const SceneResult& r : previous.results) done_before.insert({r.pipeline, r.scene});
  // Earlier results of this shard's scenes carry over (resume); others are not ours to report.
  std::set<std::string> my_names;
  for (const auto& ref : mine) my_names.insert(ref.name);
  for (const SceneResult& r : previous.results) {
    if (my_names.count(r.scene) != 0) run.results.push_back(r);
  }

  size_t total = 0, done = 0;
  for (const auto& ref : mine) {
    for (const PipelineSpec& spec : options.pipelines) total += done_before.count({spec.name, ref.name}) == 0;
  }
  Context context;
  context.num_threads = options.num_threads;
  context.max_memory_bytes = options.max_memory_bytes;
  context.fuse = options.fuse;
  for (const datasets::SceneRef& ref : mine) {
    bool needed = false;
    for (const PipelineSpec& spec : options.pipelines) needed |= done_before.count({spec.name, ref.name}) == 0;
    if (!needed) continue;
    const datasets::Scene scene = datasets::LoadScene(ref);
    for (size_t p = 0; p < pipelines.size(); ++p) {
      const PipelineSpec& spec = options.pipelines[p];
      if (done_before.count({spec.name, ref.name}) != 0) continue;
      StereoFrame frame = datasets::MakeFrame(scene);
      if (options.min_disparity) frame.min_disparity = *options.min_disparity;
      if (options.max_disparity) frame.max_disparity = *options.max_disparity;
      SceneResult result;
      try {
        const auto start = std::chrono::steady_clock::now();
        pipelines[p].Run(context, &frame);
        result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (frame.disparity.empty()) throw Error("the pipeline left no disparity map");
        // Scenes without GT (benchmark test splits) are run and saved but not scored.
        if (!scene.ground_truth.empty()) result.metrics = ScoreScene(scene, frame.disparity);
        if (!options.out_dir.empty()) {
          WriteSubmission(options.out_dir, spec.name, ref, frame.disparity, result.seconds);
        }
      } catch (const Error& e) {
        throw Error("scene '" + ref.name + "', pipeline '" + spec.name + "': " + e.what());
      }
      result.pipeline = spec.name;
      result.dataset = ref.dataset;
      result.scene = ref.name;
      result.width = scene.left.width();
      result.height = scene.left.height();
      result.min_disparity = frame.min_disparity;
      result.max_disparity = frame.max_disparity;
      run.results.push_back(result);
      ++done;
      if (on_result) on_result(done, total, result);
    }
  }
  SortResults(&run);
  return run;
}

}  // namespace stereo::eval
