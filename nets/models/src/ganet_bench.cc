// stereo_bench_ganet: inference and training-iteration time and peak memory of GANet-deep on
// random input (the weights do not change the work). tools/bench_ganet_torch.py runs this binary
// and the official model (PyTorch re-implementation of its CUDA ops) in the same run and prints
// both with the ratios.
//
//   stereo_bench_ganet [--size 528x240] [--maxdisp 192] [--train] [--runs 3] [--warmup 1] [--threads 0] [--json]
//
// Inference: eval mode under NoGradGuard. Training iteration: train mode, forward of the three
// outputs, the 0.2/0.6/1.0 loss, backward and one Adam step. Times are medians of --runs after --warmup
// untimed runs (wall and process CPU time); peak memory is the process's peak RSS (getrusage) after everything ran. Exit code 2 on
// bad arguments, 1 on errors.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "stereo/nn/models/ganet_deep.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/optim.h"

namespace {

using namespace stereo::nn;
using namespace stereo::nn::models;

double Now() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Process CPU time (all threads), ms: on a shared machine it stays meaningful when wall time does not.
double CpuMs() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return (static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e3 +
          static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-3);
}

double PeakRssMiB() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

int Usage(const std::string& message) {
  std::fprintf(stderr, "stereo_bench_ganet: %s\nusage: stereo_bench_ganet [--model ganet_deep] [--size WxH] "
               "[--maxdisp N] [--train] [--runs N] [--warmup N] [--threads N] [--json]\n", message.c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  int64_t w = 528, h = 240;
  int maxdisp = 192, runs = 3, threads = 0, warmup = 1;
  bool train = false, json = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* flag) -> const char* {
      if (i + 1 >= argc) return nullptr;
      (void)flag;
      return argv[++i];
    };
    if (a == "--train") {
      train = true;
    } else if (a == "--json") {
      json = true;
    } else if (a == "--model") {
      const char* v = value("--model");
      if (!v) return Usage("--model needs a value");
      if (std::string(v) != "ganet_deep") return Usage(std::string("--model: unknown model '") + v + "' (ganet_deep)");
    } else if (a == "--size") {
      const char* v = value("--size");
      if (!v || std::sscanf(v, "%ldx%ld", &w, &h) != 2 || w <= 0 || h <= 0) return Usage("--size: expected WxH");
    } else if (a == "--maxdisp") {
      const char* v = value("--maxdisp");
      if (!v) return Usage("--maxdisp needs a value");
      maxdisp = std::atoi(v);
    } else if (a == "--runs") {
      const char* v = value("--runs");
      if (!v || (runs = std::atoi(v)) < 1 || runs > 100) return Usage("--runs: expected 1..100");
    } else if (a == "--warmup") {
      const char* v = value("--warmup");
      if (!v || (warmup = std::atoi(v)) < 0 || warmup > 10) return Usage("--warmup: expected 0..10");
    } else if (a == "--threads") {
      const char* v = value("--threads");
      if (!v) return Usage("--threads needs a value");
      threads = std::atoi(v);
    } else {
      return Usage("unknown argument '" + a + "'");
    }
  }
  if (w % 48 != 0 || h % 48 != 0) return Usage("--size: both sides must be multiples of 48");
  try {
    stereo::SetNumThreads(threads);
    GanetDeepOptions o;
    o.max_disparity = maxdisp;
    GanetDeep net(o);
    Rng rng(1);
    const Tensor left = Tensor::Randn({1, 3, h, w}, &rng), right = Tensor::Randn({1, 3, h, w}, &rng);
    const Tensor gt = Tensor::Rand({1, h, w}, 0.0, maxdisp - 1.0, &rng);
    std::vector<double> times, cpu;
    if (!train) {
      net.Eval();
      NoGradGuard guard;
      for (int r = 1 - warmup; r <= runs; ++r) {
        const double t0 = Now(), c0 = CpuMs();
        const GanetOutputs out = net.Forward(left, right);
        (void)out.disp2.data<float>();
        if (r > 0) times.push_back(Now() - t0);
        if (r > 0) cpu.push_back(CpuMs() - c0);
      }
    } else {
      net.Train();
      Adam adam({{net.Parameters()}}, AdamOptions{});
      for (int r = 1 - warmup; r <= runs; ++r) {
        const double t0 = Now(), c0 = CpuMs();
        adam.ZeroGrad();
        const Tensor loss = net.Loss(net.Forward(left, right), gt);
        loss.Backward();
        adam.Step();
        if (r > 0) times.push_back(Now() - t0);
        if (r > 0) cpu.push_back(CpuMs() - c0);
      }
    }
    const double ms = Median(times), cpu_ms = Median(cpu), peak = PeakRssMiB();
    if (json) {
      std::printf("{\"model\": \"ganet_deep\", \"size\": \"%ldx%ld\", \"maxdisp\": %d, \"mode\": \"%s\", "
                  "\"threads\": %d, \"runs\": %d, \"median_ms\": %.1f, \"min_ms\": %.1f, \"max_ms\": %.1f, "
                  "\"cpu_ms\": %.1f, \"peak_rss_mib\": %.0f, \"parameters\": %ld}\n",
                  w, h, maxdisp, train ? "train" : "inference", stereo::NumThreads(), runs, ms,
                  *std::min_element(times.begin(), times.end()), *std::max_element(times.begin(), times.end()),
                  cpu_ms, peak, static_cast<long>(net.NumParameters()));
    } else {
      std::printf("ganet_deep %ldx%ld maxdisp %d, %s, %d threads: median %.1f ms over %d runs (%.1f..%.1f), "
                  "CPU %.1f ms, peak RSS %.0f MiB\n", w, h, maxdisp, train ? "training iteration" : "inference",
                  stereo::NumThreads(), ms, runs, *std::min_element(times.begin(), times.end()),
                  *std::max_element(times.begin(), times.end()), cpu_ms, peak);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "stereo_bench_ganet: %s\n", e.what());
    return 1;
  }
  return 0;
}
