# stereo::support -- pieces shared by several stage libraries: the cross-based support arms
# (used by aggregation's cbca and refine's region voting) and the cost stages' input checks and
# row helpers (used by census, costs and the baselines).
stereo_add_library(NAME stereo_support ALIAS support
  SOURCES src/cross_arms.cc src/cross_arm_rows.cc src/cross_arm_bytes.cc src/cross_arm_bytes_avx2.cc src/cost_common.cc
  DEPS stereo::core)
stereo_avx2_kernel_sources(TARGET stereo_support SOURCES src/cross_arm_rows.cc src/cross_arm_bytes_avx2.cc)
