// Pipeline: an ordered list of stages that it owns, checked and timed.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "stereo/core/context.h"
#include "stereo/core/frame.h"
#include "stereo/core/stage.h"

namespace stereo {

struct StageTiming {
  std::string name;
  double wall_ms = 0.0;
  double cpu_ms = 0.0;        // CPU time of the whole process (all threads) during the stage
  size_t peak_rss_bytes = 0;  // process peak resident memory after the stage (VmHWM)
  bool fused = false;         // several stages run as one fused kernel; name = "census>sgm>wta"
};

class Pipeline {
 public:
  Pipeline() = default;
  Pipeline(Pipeline&&) = default;
  Pipeline& operator=(Pipeline&&) = default;

  void Add(std::unique_ptr<Stage> stage);
  size_t size() const { return stages_.size(); }
  const Stage& stage(size_t i) const { return *stages_[i]; }

  // Why the stages cannot run in this order, or nothing: the first stage whose inputs no earlier
  // stage produces ("stage 3 'lr_check' needs disparity_right, which no earlier stage produces"),
  // an empty pipeline, or one that produces no disparity (then `stage` is the last one). Add()
  // keeps the fields produced so far, so this reads the one walk over the stages that Add made;
  // Validate, Run and BuildPipeline (spec.h) all rely on it.
  struct Problem {
    size_t stage = 0;  // index of the stage at fault
    std::string message;
  };
  std::optional<Problem> FindProblem() const;
  // Throws InvalidArgument with FindProblem()'s message.
  void Validate() const;

  // Checks the frame (images non-empty, same size and channels, range non-empty and not wider
  // than the image), then runs every stage in order. Timings of this run are in timings().
  // With context.fuse, runs of adjacent stages that have a registered fused kernel (fusion.h)
  // run as that kernel instead: same results, one timing entry (StageTiming::fused), and the
  // fields the kernel drops (frame->cost) are left empty.
  void Run(const Context& context, StereoFrame* frame);
  const std::vector<StageTiming>& timings() const { return timings_; }

  // "census(w=9,h=7) > sgm > wta": the stage names joined (for tables and logs).
  std::string Describe() const;

 private:
  struct Step {
    const Stage* stage;
    std::string name;  // the stage's name, or the fused stages' names joined by '>'
    bool fused;
  };
  // The steps of a fused run: built at the first fused Run after the last Add.
  const std::vector<Step>& FusedPlan();

  std::vector<std::unique_ptr<Stage>> stages_;
  FieldSet produced_ = kFieldImages;         // by all stages so far
  std::optional<Problem> missing_input_;     // the first stage that lacks an input
  std::vector<StageTiming> timings_;
  std::vector<std::unique_ptr<Stage>> fused_stages_;
  std::vector<Step> fused_plan_;
  bool planned_ = false;
};

// Checks that a frame can be processed: non-empty same-size images, a non-empty disparity range
// whose width (num_disparities) does not exceed the image width. Throws InvalidArgument.
void ValidateFrame(const StereoFrame& frame);

// Current and peak resident set size of this process (Linux /proc/self/status), 0 if unknown.
size_t CurrentRssBytes();
size_t PeakRssBytes();
// CPU time (user + system, all threads) this process has used so far, in milliseconds. On a
// shared machine it is a steadier speed figure than wall time for single-threaded runs.
double ProcessCpuMs();

}  // namespace stereo
