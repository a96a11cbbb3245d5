// Shared pieces of bench-nn: one result row, the timing rule.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "stereo/nn/bench.h"

namespace stereo::nn::kernels::internal {

using BenchOptions = BenchNnOptions;

struct OpResult {
  std::string name, shape;
  double fwd_ms = 0, bwd_ms = 0, gflops = 0, bwd_gflops = 0, peak_fraction = 0;
  double fwd_cpu_ms = 0, bwd_cpu_ms = 0;  // process CPU time, all threads (robust to a loaded machine)
  double cpu_peak_fraction = 0;           // forward GFLOP per CPU-second / the FMA loop's
  // Memory-bound ops: the minimal bytes a pass must move (inputs read once + outputs written once)
  // over its time; 0 for the convolutions (their figure is gflops).
  double fwd_gbps = 0, bwd_gbps = 0;
  // Convolutions: the backward's two halves timed apart (medians of their own runs, so they need
  // not add up to bwd_ms): backward-data (dx) and backward-weight (dw + bias); 0 for other ops.
  double dx_ms = 0, dw_ms = 0, dx_cpu_ms = 0, dw_cpu_ms = 0;
};

// Median wall time (ms) of `runs` calls after a warm-up; *cpu_ms gets the median CPU time.
double MedianMs(int runs, const std::function<void()>& fn, double* cpu_ms);

// "1x3x5" from dims.
std::string Dims(const std::vector<long>& dims);

// The non-convolution ops of stereo::nn (bench_ops.cc), appended to *results.
void RunOpBenches(const BenchOptions& options, std::vector<OpResult>* results);

// The NoGrad peak-memory probe (bench_memory.cc): a LaC-sized inference chain; prints its report
// (JSON object members when json, else a table) to stdout.
struct MemoryReport {
  std::string chain;               // what ran
  double largest_live_mib = 0;     // largest sum of the activations the chain holds at once (counted per step)
  double workspace_mib = 0;        // Conv3dWorkspaceBytes of the chain's largest conv
  double pool_peak_mib = 0;        // peak bytes held by the buffer pool (live + cached)
  double pool_peak_live_mib = 0;   // peak bytes of live pool buffers
  double vm_hwm_delta_mib = 0;     // growth of the process's peak RSS during the chain
  double ms = 0;                   // wall time of the chain
  // The same chain with the pool's footprint bound off (every dead buffer cached): the "before".
  double unbounded_pool_peak_mib = 0;
  double unbounded_vm_hwm_delta_mib = 0;
};
MemoryReport RunMemoryProbe(const BenchOptions& options);

}  // namespace stereo::nn::kernels::internal
