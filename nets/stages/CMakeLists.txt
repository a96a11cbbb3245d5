# stereo::nn_stages -- the networks as ordinary pipeline stages (lac_gwcnet, learned_cost, ...)
# and the frame <-> tensor bridge. Links the CNN engine; the classical stages never do.
stereo_add_library(NAME stereo_nn_stages ALIAS nn_stages
  SOURCES src/frame_bridge.cc src/ganet_stage.cc src/lac_gwcnet_stage.cc src/learned_cost_stage.cc src/register.cc
          ${CMAKE_CURRENT_BINARY_DIR}/learned_cost_weights.cc
  DEPS stereo::core stereo::nn_models stereo::census)

# The learned_cost default weights (weights/learned_cost.safetensors, trained by
# configs/learned_cost.yaml) compiled in as a byte array, so the `hybrid` preset runs without
# --weights. Re-configures when the file changes; without the file the array is empty and the
# stage asks for weights=FILE.
set(_weights ${CMAKE_CURRENT_SOURCE_DIR}/weights/learned_cost.safetensors)
set(STEREO_LEARNED_COST_BYTES "")
if(EXISTS ${_weights})
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_weights})
  file(READ ${_weights} _hex HEX)
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "'\\\\x\\1'," STEREO_LEARNED_COST_BYTES "${_hex}")
endif()
configure_file(src/learned_cost_weights.cc.in ${CMAKE_CURRENT_BINARY_DIR}/learned_cost_weights.cc @ONLY)
