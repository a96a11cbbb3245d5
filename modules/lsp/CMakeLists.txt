# stereo::lsp -- Local Similarity Patterns (LaC Eq. 1): the network's LSP block on stereo::nn.
stereo_add_library(NAME stereo_lsp ALIAS lsp
  SOURCES src/lsp_block.cc
  DEPS stereo::nn)
