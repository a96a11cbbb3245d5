# stereo::aggregation — cost aggregation and optimisation stages (box, cbca, sgm, scanline, wta).
stereo_add_library(NAME stereo_aggregation ALIAS aggregation
  SOURCES
    src/box.cc
    src/cbca.cc
    src/cbca_long_arms.cc
    src/cbca_line_avx2.cc
    src/cbca_line_avx512.cc
    src/cbca_planes.cc
    src/cbca_planes_avx2.cc
    src/cbca_planes_avx512.cc
    src/cbca_planes_scalar.cc
    src/fused_bounded.cc
    src/fused_census_sgm_wta.cc
    src/register.cc
    src/scanline.cc
    src/scanline_paths_avx2.cc
    src/scanline_step_avx2.cc
    src/scanline_step_avx512.cc
    src/sgm.cc
    src/sgm_avx2.cc
    src/sgm_avx2_u8.cc
    src/sgm_scalar.cc
    src/wta.cc
    src/wta_row_parts.cc
  DEPS stereo::core stereo::support stereo::census)
# GCC's generic/Zen tuning splits unaligned 256-bit loads and stores into two 128-bit halves; the
# SGM and WTA kernels do mostly unaligned 256-bit accesses, so keep them whole.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(stereo_aggregation PRIVATE
    -mno-avx256-split-unaligned-load -mno-avx256-split-unaligned-store)
endif()
# The cbca and scanline inner loops run over the disparity (scanline) or along rows (cbca) with
# trip counts unknown at compile time; -O2's very-cheap vectoriser skips such loops.
set_source_files_properties(src/cbca.cc src/cbca_long_arms.cc src/scanline.cc PROPERTIES COMPILE_OPTIONS "-O3")
# The files with AVX2 kernels: no AVX-512 in their baseline (StereoHelpers.cmake says why).
stereo_avx2_kernel_sources(TARGET stereo_aggregation SOURCES src/cbca_line_avx2.cc src/cbca_planes_avx2.cc src/fused_bounded.cc
  src/fused_census_sgm_wta.cc src/scanline_paths_avx2.cc src/scanline_step_avx2.cc src/sgm_avx2.cc src/sgm_avx2_u8.cc src/wta.cc)
