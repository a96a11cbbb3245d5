# stereo::census -- the Census family: census and cs_census cost stages, the transforms and the
# Hamming volume (also used by adcensus, lsp_census and the fused census > sgm > wta kernel).
stereo_add_library(NAME stereo_census ALIAS census
  SOURCES
    src/census_transform.cc
    src/hamming.cc
    src/census_cost.cc
    src/register.cc
  DEPS stereo::core stereo::support)
stereo_avx2_kernel_sources(TARGET stereo_census SOURCES src/census_transform.cc src/hamming.cc)
