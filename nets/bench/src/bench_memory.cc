// bench-nn --memory: peak memory of a NoGrad pass through GwcNet's cost-volume tail at 256x512
// input (volumes -> 3-D convs -> trilinear upsampling -> softmax -> disparity regression), next to
// the largest set of simultaneously live activations and the workspace of its largest conv.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "bench_internal.h"
#include "stereo/base/buffer_allocator.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/kernels.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn::kernels::internal {
namespace {

constexpr double kMiB = 1024.0 * 1024.0;

// A field ("VmHWM:", "VmRSS:") of /proc/self/status in bytes; 0 when unavailable.
double ProcStatusBytes(const char* field) {
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (f == nullptr) return 0;
  char line[256];
  double kb = 0;
  while (std::fgets(line, sizeof line, f)) {
    if (std::strncmp(line, field, std::strlen(field)) == 0) {
      kb = std::atof(line + std::strlen(field));
      break;
    }
  }
  std::fclose(f);
  return kb * 1024.0;
}

// Resets VmHWM to the current RSS (Linux >= 4.0); false when not permitted.
bool ResetPeakRss() {
  std::FILE* f = std::fopen("/proc/self/clear_refs", "w");
  if (f == nullptr) return false;
  const bool ok = std::fputs("5", f) >= 0;
  return std::fclose(f) == 0 && ok;
}

struct ChainFigures {
  double largest_live = 0, pool_peak = 0, pool_peak_live = 0, rss_delta = 0, ms = 0;
};

ChainFigures RunChain(int scale) {
  const int64_t d = 48 / scale, h = 64 / scale, w = 128 / scale;
  Rng rng(11);
  // Weights and BN statistics (eval mode) of dres0's two convs and a classifier conv.
  Tensor w1 = Tensor::Rand({32, 64, 3, 3, 3}, -0.05, 0.05, &rng), w2 = Tensor::Rand({32, 32, 3, 3, 3}, -0.05, 0.05, &rng);
  Tensor w3 = Tensor::Rand({1, 32, 3, 3, 3}, -0.05, 0.05, &rng);
  Tensor gamma = Tensor::Ones({32}), beta = Tensor::Zeros({32}), mean = Tensor::Zeros({32}), var = Tensor::Ones({32});
  Tensor disparities = Tensor::Arange(4 * d).Reshape({1, 4 * d, 1, 1});
  Tensor gl = Tensor::Rand({1, 320, h, w}, -1, 1, &rng), gr = Tensor::Rand({1, 320, h, w}, -1, 1, &rng);
  Tensor cl = Tensor::Rand({1, 12, h, w}, -1, 1, &rng), cr = Tensor::Rand({1, 12, h, w}, -1, 1, &rng);
  ChainFigures fig;
  // Activations held by the chain right now (by hand): the max over steps is the live bound.
  std::vector<const Tensor*> held;
  auto note = [&] {
    double bytes = 0;
    for (const Tensor* t : held) bytes += t->defined() ? static_cast<double>(t->nbytes()) : 0.0;
    fig.largest_live = std::max(fig.largest_live, bytes);
  };
  Conv3dParams same;
  same.padding = {1, 1, 1};
  ReleaseCachedBuffers();
  ResetBufferPeaks();
  const double rss_before = ProcStatusBytes("VmRSS:");
  const bool rss_reset = ResetPeakRss();
  const auto start = std::chrono::steady_clock::now();
  {
    NoGradGuard no_grad;
    Tensor gwc, cat, x, y;
    held = {&gl, &gr, &cl, &cr, &gwc, &cat, &x, &y};
    gwc = GroupCorrelationVolume(gl, gr, static_cast<int>(d), 40);
    note();
    cat = ConcatCostVolume(cl, cr, static_cast<int>(d));
    note();
    x = Concat({gwc, cat}, 1);
    note();
    gwc = cat = Tensor();
    gl = gr = cl = cr = Tensor();  // features are dead once the volume exists
    for (const Tensor* weight : {&w1, &w2}) {
      y = Conv3d(x, *weight, Tensor(), same);
      note();
      x = Tensor();
      x = BatchNorm(y, gamma, beta, mean, var, false);
      note();
      y = Tensor();
      y = Relu(x);
      note();
      x = y;
      y = Tensor();
    }
    y = Conv3d(x, w3, Tensor(), same);
    note();
    x = Tensor();
    x = InterpolateTrilinear(y, 4 * d, 4 * h, 4 * w, false);
    note();
    y = Tensor();
    x = Squeeze(x, 1);
    y = Softmax(x, 1);
    note();
    x = Tensor();
    x = Mul(y, disparities);
    note();
    y = Tensor();
    y = Sum(x, 1);
    note();
  }
  fig.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const BufferUsage usage = GetBufferUsage();
  fig.pool_peak = static_cast<double>(usage.peak_total_bytes);
  fig.pool_peak_live = static_cast<double>(usage.peak_live_bytes);
  fig.rss_delta = rss_reset ? ProcStatusBytes("VmHWM:") - rss_before : 0.0;
  ReleaseCachedBuffers();
  return fig;
}

}  // namespace

MemoryReport RunMemoryProbe(const BenchOptions& options) {
  const int scale = options.quick ? 4 : 1;
  MemoryReport report;
  report.chain = "NoGrad: gwc(40g)+concat(12c) volumes 1x64x" + Dims({48 / scale, 64 / scale, 128 / scale}) +
                 " -> 2x (conv3d 3x3x3 + BN + ReLU, 32ch) -> conv3d 32->1 -> trilinear x4 -> softmax over " +
                 std::to_string(192 / scale) + " -> disparity regression";
  ChainFigures before;
  {
    MemoryBudgetOptions unbounded;  // no budget, and every released buffer stays cached
    unbounded.what = "bench-nn memory chain";
    unbounded.bound_cache_to_live_peak = false;
    ScopedMemoryBudget scope(unbounded);
    before = RunChain(scale);
  }
  const ChainFigures after = RunChain(scale);
  report.largest_live_mib = after.largest_live / kMiB;
  // The conv scratch, as the kernels allocate it (Conv3dWorkspaceBytes: per worker thread an input
  // slab, an output tile and a tap table, per call the packed weights), for the chain's convs at
  // the threads the probe ran with; the largest (64 -> 32) is what the process must hold.
  size_t workspace = 0;
  for (const auto& [c, k] : {std::pair<int, int>{64, 32}, {32, 32}, {32, 1}}) {
    Conv3dShape conv;
    conv.c = c, conv.k = k, conv.d = 48 / scale, conv.h = 64 / scale, conv.w = 128 / scale;
    conv.t = conv.r = conv.s = 3;
    conv.pad_d = conv.pad_h = conv.pad_w = 1;
    workspace = std::max(workspace, Conv3dWorkspaceBytes(conv, options.threads));
  }
  report.workspace_mib = static_cast<double>(workspace) / kMiB;
  report.pool_peak_mib = after.pool_peak / kMiB;
  report.pool_peak_live_mib = after.pool_peak_live / kMiB;
  report.vm_hwm_delta_mib = after.rss_delta / kMiB;
  report.ms = after.ms;
  report.unbounded_pool_peak_mib = before.pool_peak / kMiB;
  report.unbounded_vm_hwm_delta_mib = before.rss_delta / kMiB;
  return report;
}

}  // namespace stereo::nn::kernels::internal
