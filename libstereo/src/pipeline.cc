#include "stereo/core/pipeline.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <sstream>

#include "stereo/core/error.h"
#include "stereo/core/parallel.h"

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

void Pipeline::Add(std::unique_ptr<Stage> stage) { stages_.push_back(std::move(stage)); }

void Pipeline::Validate() const {
  if (stages_.empty()) throw InvalidArgument("pipeline is empty");
  FieldSet produced = kFieldImages;
  for (size_t i = 0; i < stages_.size(); ++i) {
    const Stage& s = *stages_[i];
    const FieldSet missing = s.inputs() & ~produced;
    if (missing != 0) {
      throw InvalidArgument("stage " + std::to_string(i + 1) + " '" + std::string(s.name()) +
                            "' needs " + FieldNames(missing) +
                            ", which no earlier stage produces");
    }
    produced |= s.outputs();
  }
  if ((produced & kFieldDisparity) == 0) {
    throw InvalidArgument("pipeline '" + Describe() +
                          "' produces no disparity; end it with an optimisation stage such as wta");
  }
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
  // Progress: stage i of n covers [i/n, (i+1)/n]; a stage's own reports are mapped into its share.
  Context stage_context = context;
  const double n = static_cast<double>(stages_.size());
  for (size_t i = 0; i < stages_.size(); ++i) {
    const auto& stage = stages_[i];
    if (context.progress) {
      stage_context.progress = [&context, i, n](double f) {
        context.progress((static_cast<double>(i) + std::min(1.0, std::max(0.0, f))) / n);
      };
      context.progress(static_cast<double>(i) / n);
    }
    const double cpu_start = ProcessCpuMs();
    const auto start = std::chrono::steady_clock::now();
    stage->Run(stage_context, frame);
    const auto stop = std::chrono::steady_clock::now();
    StageTiming t;
    t.name = std::string(stage->name());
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
