// Standalone `stereo_bench_nn`: the same benchmark as `stereo bench-nn`.
#include "stereo/nn/bench.h"

int main(int argc, char** argv) { return stereo::nn::kernels::RunBenchNn(argc, argv); }
