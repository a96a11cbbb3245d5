// `stereo bench-nn --model SPEC`: one network's inference (or training iteration) timed on random
// inputs of a given size, with the process's peak RSS, in a fresh process per model so the peak
// is the model's own. tools/bench_lac_torch.py runs the official PyTorch model the same way and
// prints both side by side.
#include <algorithm>
#include <chrono>
#include <functional>
#include <memory>
#include <cstdio>
#include <string>
#include <vector>

#include "cli_util.h"
#include "commands.h"
#include "flags.h"
#include "network_flags.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/models/lac_loss.h"
#include "stereo/nn/optim.h"
#include "stereo/nn/stages/lac_gwcnet_stage.h"
#include "stereo/stages/builtin.h"

namespace stereo::cli {

namespace {

// One timed step of `net` on random inputs (sides padded up to `multiple`): an eval-mode
// inference, or with `train` a training iteration (forward, loss(net, left, right, gt) against a
// random ground truth, backward, Adam step; the outputs are freed before the backward pass).
template <typename Net, typename LossFn>
std::function<void()> MakeStep(std::shared_ptr<Net> net, int multiple, int max_disparity, int width, int height,
                               bool train, nn::Rng* rng, LossFn loss) {
  const int64_t h = (height + multiple - 1) / multiple * multiple, w = (width + multiple - 1) / multiple * multiple;
  const nn::Tensor left = nn::Tensor::Randn({1, 3, h, w}, rng), right = nn::Tensor::Randn({1, 3, h, w}, rng);
  const nn::Tensor gt = nn::Tensor::Rand({1, h, w}, 1.0, max_disparity - 1.0, rng);
  if (!train) {
    net->Eval();
    return [net, left, right] {
      nn::NoGradGuard no_grad;
      nn::Tensor d = net->Run(left, right).disparity;
    };
  }
  net->Train();
  auto adam = std::make_shared<nn::Adam>(std::vector<nn::ParamGroup>{{net->Parameters()}}, nn::AdamOptions{});
  return [net, left, right, gt, adam, loss] {
    adam->ZeroGrad();
    nn::Tensor total = loss(*net, left, right, gt);
    total.Backward();
    adam->Step();
  };
}

}  // namespace

int RunBenchModel(int argc, char** argv) {
  std::string model = "lac_gwcnet", size = "512x256";
  int runs = 3, threads = 2;
  bool json = false, train = false;
  FlagParser flags("bench-nn", "--model SPEC [--size WxH] [--train] [--runs N] [--json]",
                   "Times one network on random inputs: the median of --runs inference passes (eval mode,\n"
                   "no autograd) or, with --train, of training iterations (forward, the official loss\n"
                   "against a random ground truth, backward, Adam step), and the process's peak RSS.\n"
                   "Weights are random (timing does not depend on them). Compare with the official PyTorch\n"
                   "model in the same run: tools/bench_lac_torch.py --ours build/bin/stereo (GA-Net:\n"
                   "tools/bench_ganet_torch.py).");
  flags.String("", "--model", &model, "SPEC", "network spec, e.g. lac_gwcnet, 'lac_gwcnet(refine=dsr)', ganet_deep, lac_ganet (default lac_gwcnet)");
  flags.String("", "--size", &size, "WxH", "input width x height (default 512x256)");
  flags.Int("", "--runs", &runs, "timed runs after one warm-up run, 1..100 (default 3)");
  flags.Int("", "--threads", &threads, "worker threads, -1 = all cores (default 2)");
  flags.Bool("--train", &train, "time a training iteration instead of inference");
  bool no_recompute = false;
  flags.Bool("--no-recompute", &no_recompute, "--train, LaC-GwcNet: keep every activation instead of recomputing segments");
  flags.Bool("--json", &json, "print one JSON object (median_ms, peak_rss_mb, ...)");
  if (!flags.Parse(argc, argv)) return 0;
  if (runs < 1 || runs > 100) throw UsageError("--runs: expected 1..100, got " + std::to_string(runs));
  if (threads == 0 || threads < -1) throw UsageError("--threads: expected -1 or a positive count");
  int width = 0, height = 0;
  ParseSizeFlag(size, "--size", &width, &height);
  const NetworkSpec network = ParseNetworkSpec(model, "--model");
  SetNumThreads(threads);

  nn::Rng rng(1);
  std::function<void()> step;
  std::shared_ptr<nn::Module> net;
  if (network.is_ganet()) {
    const nn::GanetStageOptions stage = network.GanetOptions();
    auto ganet = std::make_shared<nn::models::LacGanet>(stage.ToModelOptions());
    step = MakeStep(ganet, 48, stage.max_disparity, width, height, train, &rng,
                    [](nn::models::LacGanet& n, const nn::Tensor& l, const nn::Tensor& r, const nn::Tensor& gt) {
                      return n.Loss(n.Run(l, r), gt).total;
                    });
    net = ganet;
  } else {
    const nn::LacGwcNetStageOptions stage = network.LacGwcNetOptions();
    auto lac = std::make_shared<nn::models::LacGwcNet>(stage.ToModelOptions(), &rng);
    lac->set_keep_volumes(false);  // as the stage and the trainer run it
    lac->set_recompute(!no_recompute);
    step = MakeStep(lac, 16, stage.max_disparity, width, height, train, &rng,
                    [](nn::models::LacGwcNet& n, const nn::Tensor& l, const nn::Tensor& r, const nn::Tensor& gt) {
                      return nn::models::ComputeLacLoss(n.Run(l, r), gt, n.options()).total;
                    });
    net = lac;
  }
  std::vector<double> times;
  for (int run = 0; run <= runs; ++run) {
    const auto start = std::chrono::steady_clock::now();
    step();
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (run > 0) times.push_back(ms);  // run 0 warms the buffer pool and the caches
  }
  const double median = Median(times), peak_mb = static_cast<double>(PeakRssBytes()) / (1024.0 * 1024.0);
  const double params = static_cast<double>(net->NumParameters());
  if (json) {
    std::printf("{\"model\": \"%s\", \"width\": %d, \"height\": %d, \"mode\": \"%s\", \"threads\": %d, \"runs\": %d, "
                "\"median_ms\": %.1f, \"min_ms\": %.1f, \"peak_rss_mb\": %.1f, \"parameters\": %.0f, \"recompute\": %s}\n",
                model.c_str(), width, height, train ? "train" : "inference", NumThreads(), runs, median,
                *std::min_element(times.begin(), times.end()), peak_mb, params, train && !no_recompute && !network.is_ganet() ? "true" : "false");
  } else {
    std::printf("model     %s (%.0f parameters)\n", model.c_str(), params);
    std::printf("input     %dx%d, %s, %d thread(s), %d run(s) after a warm-up\n", width, height,
                train ? (no_recompute || network.is_ganet() ? "training iteration (every activation kept)" : "training iteration (segments recomputed)")
                      : "inference",
                NumThreads(), runs);
    std::printf("median    %.1f ms (min %.1f)\n", median, *std::min_element(times.begin(), times.end()));
    std::printf("peak RSS  %.1f MiB\n", peak_mb);
  }
  return 0;
}

}  // namespace stereo::cli
