// bench-nn: times the CNN kernels and the other ops of stereo::nn on the layer shapes of LaC-GwcNet
// at 256x512 input, and (memory) measures the peak memory of a NoGrad inference chain. The
// `stereo bench-nn` command (apps/bench_nn_command.cc) maps its flags onto BenchNnOptions.
#pragma once

#include <string>

namespace stereo::nn::kernels {

struct BenchNnOptions {
  bool json = false;    // print JSON (see RunBenchNn) instead of a table
  bool quick = false;   // shapes divided by 4 per spatial dim, for a smoke run of a few seconds
  bool memory = false;  // also run the NoGrad memory probe (only = "memory": the probe alone)
  int runs = 3;         // timed runs per pass (median reported), 1..1000
  int threads = 2;      // worker threads (as the peak micro-benchmark), 1..1000
  std::string only;     // run only the op of this name (e.g. conv2d_3x3_32to32); empty = all
  bool IsValid(std::string* error) const;
};

// Runs the benchmark and prints its report on stdout. With json:
//   {"peak_gflops": .., "peak_gflops_per_cpu_second": .., "threads": ..,
//    "ops": [{"name","shape","fwd_ms","bwd_ms","gflops","bwd_gflops","peak_fraction",
//    "fwd_cpu_ms","bwd_cpu_ms","cpu_peak_fraction","fwd_gbps","bwd_gbps"}, ..] [, "memory": {..}]}
// The peak is measured in the same run by an AVX2 FMA micro-benchmark on the same threads.
// Convolutions: gflops/peak_fraction are for the forward pass; bwd_ms is backward-data +
// backward-weight. Other ops (lsp_k3_d*, gwc_volume_g40, concat_volume_c12, trilinear_up4,
// softmax_d192, log_softmax_d192, sum_d192, grid_sample_disp, relu_3d, add_3d, mul_bcast_3d): gflops and
// peak_fraction are 0, fwd_gbps/bwd_gbps are the minimal bytes moved per second, and bwd_ms times the
// op's recorded backward rule alone.
// *_cpu_ms are process CPU times and cpu_peak_fraction the forward's GFLOP per CPU-second over the
// FMA loop's: on a shared, oversubscribed machine these stay meaningful when wall times do not.
// Throws InvalidArgument (naming the option) for options that fail IsValid or an `only` that
// names no op.
void RunBenchNn(const BenchNnOptions& options);

// The --help text of `stereo bench-nn`: what each figure means.
const char* BenchNnDescription();

}  // namespace stereo::nn::kernels
