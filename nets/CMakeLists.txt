# stereo::nn — from-scratch CNN engine: tensors, autograd, ops, modules, safetensors, optimisers.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/kernels/CMakeLists.txt)
  add_subdirectory(kernels)
endif()

set(STEREO_NN_SOURCES
  src/autograd.cc
  src/buffer_pool.cc
  src/conv_kernels.cc
  src/op_util.cc
  src/ops_conv.cc
  src/ops_elementwise.cc
  src/ops_reduce.cc
  src/ops_shape.cc
  src/tensor.cc)
set(STEREO_NN_EXTRA_SOURCES "")
foreach(src ops_norm ops_resample ops_stereo ops_loss grad_check json safetensors module layers optim checkpoint)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/${src}.cc)
    list(APPEND STEREO_NN_EXTRA_SOURCES src/${src}.cc)
  endif()
endforeach()

stereo_add_library(NAME stereo_nn ALIAS nn
  SOURCES ${STEREO_NN_SOURCES} ${STEREO_NN_EXTRA_SOURCES}
  DEPS stereo::core Eigen3::Eigen)
if(TARGET stereo_nn_kernels)
  target_link_libraries(stereo_nn PUBLIC stereo::nn_kernels)
  target_compile_definitions(stereo_nn PRIVATE STEREO_NN_HAVE_KERNELS)
endif()
