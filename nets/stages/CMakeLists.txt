# stereo::nn_stages -- the networks as ordinary pipeline stages (lac_gwcnet, ...) and the
# frame <-> tensor bridge. Links the CNN engine; the classical stages never do.
stereo_add_library(NAME stereo_nn_stages ALIAS nn_stages
  SOURCES src/frame_bridge.cc src/ganet_stage.cc src/lac_gwcnet_stage.cc src/register.cc
  DEPS stereo::core stereo::nn_models)
