# stereo::lsp -- Local Similarity Patterns (LaC Eq. 1): the network's LSP block on stereo::nn.
stereo_add_library(NAME stereo_lsp ALIAS lsp
  SOURCES src/lsp_block.cc
  DEPS stereo::core stereo::nn)  # core: the options schema

# stereo::lsp_cost -- the classical LSP matching cost (lsp, lsp_ad, lsp_census stages) computed
# directly on image features; no CNN engine. -O3 vectorises the per-disparity loops;
# -ffp-contract=off keeps every sum in the naive order (the tests compare exactly).
stereo_add_library(NAME stereo_lsp_cost ALIAS lsp_cost
  SOURCES src/lsp_descriptor.cc src/lsp_cost.cc
  DEPS stereo::core stereo::census)
target_compile_options(stereo_lsp_cost PRIVATE -O3 -ffp-contract=off)
