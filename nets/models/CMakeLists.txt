# stereo::nn_models -- the networks of the learned stages, built on stereo::nn, the LSP block
# (stereo::lsp) and the learned refinements (stereo::refine_learned).
stereo_add_library(NAME stereo_nn_models ALIAS nn_models
  SOURCES src/ganet_deep.cc src/ganet_inputs.cc src/gwcnet_features.cc src/lac_ganet.cc src/lac_gwcnet.cc src/lac_loss.cc
          src/learned_cost_loss.cc src/learned_cost_net.cc
  DEPS stereo::nn stereo::lsp stereo::refine_learned)

# GANet-deep timing (not a test): tools/bench_ganet_torch.py runs it next to PyTorch.
add_executable(stereo_bench_ganet src/ganet_bench.cc)
target_link_libraries(stereo_bench_ganet PRIVATE stereo::nn_models)
