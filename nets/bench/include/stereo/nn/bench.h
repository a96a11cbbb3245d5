// bench-nn: times the CNN kernels and the other ops of stereo::nn on the layer shapes of LaC-GwcNet
// at 256x512 input, and (--memory) measures the peak memory of a NoGrad inference chain.
#pragma once

namespace stereo::nn::kernels {

// Entry point of `stereo bench-nn` (argv[0] is the command name, not parsed). Options:
//   --json     print {"peak_gflops": .., "peak_gflops_per_cpu_second": .., "threads": ..,
//              "ops": [{"name","shape","fwd_ms","bwd_ms","gflops","bwd_gflops","peak_fraction",
//              "fwd_cpu_ms","bwd_cpu_ms","cpu_peak_fraction","fwd_gbps","bwd_gbps"}, ..]
//              [, "memory": {..}]} instead of a table
//   --memory   also run the NoGrad memory probe (or --only memory for the probe alone)
//   --quick    smaller shapes, for a smoke run of a few seconds
//   --runs N   timed runs per pass (median reported), default 3
//   --threads N  worker threads (default 2, as the peak micro-benchmark)
//   --only OP  run only the op of that name (e.g. conv2d_3x3_32to32)
// The peak is measured in the same run by an AVX2 FMA micro-benchmark on the same threads.
// Convolutions: gflops/peak_fraction are for the forward pass; bwd_ms is backward-data +
// backward-weight. Other ops (lsp_k3_d*, gwc_volume_g40, concat_volume_c12, trilinear_up4,
// softmax_d192, log_softmax_d192, sum_d192, grid_sample_disp, relu_3d, add_3d, mul_bcast_3d): gflops and
// peak_fraction are 0, fwd_gbps/bwd_gbps are the minimal bytes moved per second, and bwd_ms times the
// op's recorded backward rule alone.
// *_cpu_ms are process CPU times and cpu_peak_fraction the forward's GFLOP per CPU-second over the
// FMA loop's: on a shared, oversubscribed machine these stay meaningful when wall times do not.
// Returns 0 on success, 2 on bad arguments (message on stderr).
int RunBenchNn(int argc, char** argv);

}  // namespace stereo::nn::kernels
