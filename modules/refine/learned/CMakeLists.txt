# stereo::refine_learned -- the learned refinements of LaC on stereo::nn (CSR, DSR and the
# StereoDRNet-style ConvNet refinement). Separate from stereo::refine so that classical users
# never link the CNN engine.
stereo_add_library(NAME stereo_refine_learned ALIAS refine_learned
  SOURCES src/unet.cc src/self_reassembly.cc src/convnet_refine.cc
  DEPS stereo::core stereo::nn)  # core: the options schema
