#include "stereo/core/pipeline.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <sstream>

#include "stereo/base/error.h"
#include "stereo/core/fusion.h"
#include "stereo/base/parallel.h"

namespace stereo {
namespace {

size_t ReadStatusKb(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::string prefix = std::string(key) + ":";
  while (std::getline(in, line)) {
    if (line.compare(0, prefix.size(), prefix) == 0) {
      std::istringstream fields(line.substr(prefix.size()));
      size_t kb = 0;
      fields >> kb;
      return kb * 1024;
    }
  }
  return 0;
}

}  // namespace

size_t CurrentRssBytes() { return ReadStatusKb("VmRSS"); }
size_t PeakRssBytes() { return ReadStatusKb("VmHWM"); }

double ProcessCpuMs() {
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0.0;
  auto ms = [](const timeval& t) { return t.tv_sec * 1e3 + t.tv_usec * 1e-3; };
  return ms(usage.ru_utime) + ms(usage.ru_stime);
}

const char* StageKindName(StageKind kind) {
  switch (kind) {
    case StageKind::kCost: return "cost";
    case StageKind::kAggregation: return "aggregation";
    case StageKind::kOptimization: return "optimisation";
    case StageKind::kRefinement: return "refinement";
  }
  return "?";
}

std::string FieldNames(FieldSet fields) {
  static const std::pair<Field, const char*> kNames[] = {
      {kFieldImages, "images"},
      {kFieldCost, "cost"},
      {kFieldDisparity, "disparity"},
      {kFieldDisparityRight, "disparity_right"},
      {kFieldConfidence, "confidence"},
      {kFieldOutliers, "outliers"},
  };
  std::string out;
  for (const auto& [field, name] : kNames) {
    if (fields & field) out += (out.empty() ? "" : ", ") + std::string(name);
  }
  return out;
}

void Pipeline::Add(std::unique_ptr<Stage> stage) {
  const FieldSet missing = stage->inputs() & ~produced_;
  if (missing != 0 && !missing_input_) {
    missing_input_ = Problem{stages_.size(), "stage " + std::to_string(stages_.size() + 1) + " '" +
                                                 std::string(stage->name()) + "' needs " + FieldNames(missing) +
                                                 ", which no earlier stage produces"};
  }
  produced_ |= stage->outputs();
  stages_.push_back(std::move(stage));
  planned_ = false;
}

const std::vector<Pipeline::Step>& Pipeline::FusedPlan() {
  if (planned_) return fused_plan_;
  fused_plan_.clear();
  fused_stages_.clear();
  const std::vector<FusedKernel> kernels = FusionRegistry::Global().Kernels();
  const size_t n = stages_.size();
  for (size_t i = 0; i < n;) {
    bool fused = false;
    for (const FusedKernel& kernel : kernels) {
      const size_t m = kernel.stages.size();
      if (i + m > n) continue;
      bool match = true;
      for (size_t k = 0; k < m && match; ++k) match = stages_[i + k]->name() == kernel.stages[k];
      if (!match) continue;
      // A later stage that reads a dropped field before anything rewrites it keeps the chain staged.
      FieldSet dropped = kernel.drops;
      for (size_t j = i + m; j < n && match; ++j) {
        match = (stages_[j]->inputs() & dropped) == 0;
        dropped &= ~stages_[j]->outputs();
      }
      if (!match) continue;
      std::vector<const Stage*> group;
      std::string name;
      for (size_t k = 0; k < m; ++k) {
        group.push_back(stages_[i + k].get());
        name += (k ? ">" : "") + std::string(stages_[i + k]->name());
      }
      std::unique_ptr<Stage> stage = kernel.make(group);
      if (stage == nullptr) continue;
      fused_plan_.push_back({stage.get(), name, true});
      fused_stages_.push_back(std::move(stage));
      i += m;
      fused = true;
      break;
    }
    if (!fused) {
      fused_plan_.push_back({stages_[i].get(), std::string(stages_[i]->name()), false});
      ++i;
    }
  }
  planned_ = true;
  return fused_plan_;
}

std::optional<Pipeline::Problem> Pipeline::FindProblem() const {
  if (stages_.empty()) return Problem{0, "pipeline is empty"};
  if (missing_input_) return missing_input_;
  if ((produced_ & kFieldDisparity) == 0) {
    return Problem{stages_.size() - 1, "pipeline '" + Describe() +
                                           "' produces no disparity; end it with an optimisation stage such as wta"};
  }
  return std::nullopt;
}

void Pipeline::Validate() const {
  if (const std::optional<Problem> problem = FindProblem()) throw InvalidArgument(problem->message);
}

void ValidateFrame(const StereoFrame& frame) {
  if (frame.left.empty() || frame.right.empty()) throw InvalidArgument("left or right image is empty");
  if (frame.left.width() != frame.right.width() || frame.left.height() != frame.right.height()) {
    throw InvalidArgument("left image is " + std::to_string(frame.left.width()) + "x" +
                          std::to_string(frame.left.height()) + " but right image is " +
                          std::to_string(frame.right.width()) + "x" +
                          std::to_string(frame.right.height()) + "; they must be the same size");
  }
  if (frame.left.channels() != frame.right.channels()) {
    throw InvalidArgument("left image has " + std::to_string(frame.left.channels()) +
                          " channels but right image has " + std::to_string(frame.right.channels()));
  }
  if (frame.max_disparity <= frame.min_disparity) {
    throw InvalidArgument("disparity range [" + std::to_string(frame.min_disparity) + ", " +
                          std::to_string(frame.max_disparity) + ") is empty");
  }
  if (frame.num_disparities() > frame.left.width()) {
    throw InvalidArgument("disparity range of " + std::to_string(frame.num_disparities()) +
                          " levels is wider than the image (" + std::to_string(frame.left.width()) +
                          " px); narrow the range (a smaller maximum disparity)");
  }
}

void Pipeline::Run(const Context& context, StereoFrame* frame) {
  Validate();
  ValidateFrame(*frame);
  SetNumThreads(context.num_threads);
  timings_.clear();
  std::vector<Step> staged;
  if (!context.fuse) {
    for (const auto& stage : stages_) staged.push_back({stage.get(), std::string(stage->name()), false});
  }
  // Progress: step i of n covers [i/n, (i+1)/n]; a step's own reports are mapped into its share.
  const std::vector<Step>& steps = context.fuse ? FusedPlan() : staged;
  Context stage_context = context;
  const double n = static_cast<double>(steps.size());
  for (size_t i = 0; i < steps.size(); ++i) {
    const Step& step = steps[i];
    if (context.progress) {
      stage_context.progress = [&context, i, n](double f) {
        context.progress((static_cast<double>(i) + std::min(1.0, std::max(0.0, f))) / n);
      };
      context.progress(static_cast<double>(i) / n);
    }
    const double cpu_start = ProcessCpuMs();
    const auto start = std::chrono::steady_clock::now();
    step.stage->Run(stage_context, frame);
    const auto stop = std::chrono::steady_clock::now();
    StageTiming t;
    t.name = step.name;
    t.fused = step.fused;
    t.wall_ms = std::chrono::duration<double, std::milli>(stop - start).count();
    t.cpu_ms = ProcessCpuMs() - cpu_start;
    t.peak_rss_bytes = PeakRssBytes();
    timings_.push_back(std::move(t));
  }
  if (context.progress) context.progress(1.0);
}

std::string Pipeline::Describe() const {
  std::string out;
  for (const auto& s : stages_) out += (out.empty() ? "" : " > ") + std::string(s->name());
  return out;
}

void CheckMemoryBudget(const Context& context, size_t bytes, const std::string& what) {
  if (context.max_memory_bytes == 0 || bytes <= context.max_memory_bytes) return;
  throw ResourceError(what + " needs " + std::to_string(bytes) + " bytes but the memory budget is " +
                      std::to_string(context.max_memory_bytes) +
                      " bytes; raise the budget, or use a smaller disparity range or a smaller image/tile");
}

}  // namespace stereo
