# stereo::costs -- pixel-wise and combination matching-cost stages (AD, BT, gradient, AD-Census).
# AD-Census's Census term comes from stereo::census.
stereo_add_library(NAME stereo_costs ALIAS costs
  SOURCES
    src/ad_cost.cc
    src/bt_cost.cc
    src/grad_cost.cc
    src/adcensus_cost.cc
    src/adcensus_row_avx512.cc
    src/register.cc
  DEPS stereo::core stereo::support stereo::census)
