# stereo::stages -- every stage and preset shipped with the toolkit in one call
# (RegisterBuiltinStages, builtin.h) and the one-call Match API (match.h) on top of it. It sits
# above the stage modules and nets/stages, which it registers; nothing below links it.
stereo_add_library(NAME stereo_stages ALIAS stages
  SOURCES src/builtin.cc src/match.cc
  DEPS stereo::core stereo::census stereo::costs stereo::baselines stereo::lsp_cost stereo::aggregation
       stereo::refine stereo::nn_stages)
