# stereo::costs -- pixel-wise and combination matching-cost stages (AD, BT, gradient, AD-Census).
# AD-Census's Census term comes from stereo::census.
stereo_add_library(NAME stereo_costs ALIAS costs
  SOURCES
    src/ad_cost.cc
    src/bt_cost.cc
    src/bt_row_avx2.cc
    src/grad_cost.cc
    src/adcensus_cost.cc
    src/adcensus_row_avx2.cc
    src/adcensus_row_avx512.cc
    src/register.cc
  DEPS stereo::core stereo::support stereo::census)
# The files with AVX2 kernels: no AVX-512 in their baseline (StereoHelpers.cmake says why).
stereo_avx2_kernel_sources(TARGET stereo_costs SOURCES src/adcensus_row_avx2.cc src/bt_row_avx2.cc)
