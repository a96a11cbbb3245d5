# stereo::nn_stages -- the networks as ordinary pipeline stages (lac_gwcnet, learned_cost, dsr,
# csr, ...) and the frame <-> tensor bridge. Links the CNN engine; the classical stages never do.

# Compiles weights/FILE into OUT (a .cc defining `const std::string& FUNCTION()`, declared in
# HEADER) as a byte array, so that a preset runs without --weights. Re-configures when the file
# changes; without the file the array is empty and the stage asks for weights=FILE.
function(stereo_embed_weights FILE FUNCTION HEADER OUT)
  set(_weights ${CMAKE_CURRENT_SOURCE_DIR}/weights/${FILE})
  set(EMBED_FILE ${FILE})
  set(EMBED_FUNCTION ${FUNCTION})
  set(EMBED_HEADER ${HEADER})
  set(EMBED_BYTES "")
  if(EXISTS ${_weights})
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_weights})
    file(READ ${_weights} _hex HEX)
    string(REGEX REPLACE "([0-9a-f][0-9a-f])" "'\\\\x\\1'," EMBED_BYTES "${_hex}")
  endif()
  configure_file(src/embedded_weights.cc.in ${OUT} @ONLY)
endfunction()

# learned_cost: configs/learned_cost.yaml (preset hybrid); dsr / csr: configs/sgm_dsr.yaml,
# configs/sgm_csr.yaml (presets sgm+dsr, sgm+csr).
set(_gen ${CMAKE_CURRENT_BINARY_DIR})
stereo_embed_weights(learned_cost.safetensors EmbeddedLearnedCostWeights learned_cost_stage.h ${_gen}/learned_cost_weights.cc)
stereo_embed_weights(dsr.safetensors EmbeddedDsrWeights self_reassembly_stage.h ${_gen}/dsr_weights.cc)
stereo_embed_weights(csr.safetensors EmbeddedCsrWeights self_reassembly_stage.h ${_gen}/csr_weights.cc)

stereo_add_library(NAME stereo_nn_stages ALIAS nn_stages
  SOURCES src/frame_bridge.cc src/ganet_stage.cc src/lac_gwcnet_stage.cc src/learned_cost_stage.cc
          src/self_reassembly_stage.cc src/register.cc
          ${_gen}/learned_cost_weights.cc ${_gen}/dsr_weights.cc ${_gen}/csr_weights.cc
  DEPS stereo::core stereo::nn_models stereo::census)  # census: learned_cost's Census mix
