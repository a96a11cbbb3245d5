# stereo::support -- pieces shared by several stage libraries: the cross-based support arms
# (used by aggregation's cbca and refine's region voting).
stereo_add_library(NAME stereo_support ALIAS support
  SOURCES src/cross_arms.cc
  DEPS stereo::core)
