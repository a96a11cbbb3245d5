# stereo::refine -- refinement stages (lr_check, speckle, fill, region_voting, interpolate,
# discontinuity, subpixel_enhance, median, weighted_median).
stereo_add_library(NAME stereo_refine ALIAS refine
  SOURCES
    src/discontinuity.cc
    src/distribution.cc
    src/fill.cc
    src/interpolate.cc
    src/lr_check.cc
    src/lr_check_avx2.cc
    src/lr_check_avx512.cc
    src/median.cc
    src/median_blocks.cc
    src/refine_util.cc
    src/region_voting.cc
    src/region_voting_rows.cc
    src/register.cc
    src/speckle.cc
    src/subpixel_enhance.cc
    src/subpixel_rows.cc
    src/weighted_median.cc
  DEPS stereo::core stereo::support)
stereo_avx2_kernel_sources(TARGET stereo_refine SOURCES src/lr_check_avx2.cc src/median_blocks.cc)
