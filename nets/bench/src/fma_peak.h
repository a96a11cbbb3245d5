// Measured fp32 peak of this machine: an FMA throughput micro-benchmark at the width the conv
// GEMMs use (AVX-512 where kernels::GemmFmaLanes() is 16, else AVX2).
#pragma once

namespace stereo::nn::kernels::internal {

// GFLOP/s (2 per lane per FMA) of independent 8- or 16-lane FMA chains on `threads` threads at once, best
// of a few repetitions of about `seconds` each. Returns 0 if the CPU lacks AVX2/FMA. If non-null,
// *per_cpu_second gets the best rate per second of process CPU time (the per-core peak, which a
// loaded machine does not lower the way it lowers the wall-clock rate).
double MeasureFmaPeakGflops(int threads, double seconds, double* per_cpu_second = nullptr);

}  // namespace stereo::nn::kernels::internal
