# stereo::nn_bench — `stereo bench-nn`: the convolution kernels (stereo::nn_kernels) and the other
# ops of stereo::nn (LSP, cost volumes, interpolation, softmax, ...) on LaC-GwcNet's shapes, plus an
# inference peak-memory probe. A separate target because nn_kernels must not depend on nn.
stereo_add_library(NAME stereo_nn_bench ALIAS nn_bench
  SOURCES
    src/bench_nn.cc
    src/bench_ops.cc
    src/bench_memory.cc
    src/fma_peak.cc
  DEPS stereo::core stereo::nn stereo::nn_kernels)
# Only public headers of stereo::nn: the op benchmarks reach a recorded op's backward rule through
# RecordedBackward (autograd.h) and the pool's peak counters through tensor.h.
target_compile_options(stereo_nn_bench PRIVATE -O3)
# The command line is the CLI's: `stereo bench-nn` (apps/bench_nn_command.cc).
