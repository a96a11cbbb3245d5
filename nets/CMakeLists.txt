# stereo::nn — from-scratch CNN engine: tensors, autograd, ops, modules, safetensors, optimisers.
# The fast convolution kernels live in kernels/ (stereo::nn_kernels, another owner); without that
# folder the convolutions run on the direct loops of src/conv_kernels.cc.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/kernels/CMakeLists.txt)
  add_subdirectory(kernels)
endif()

stereo_add_library(NAME stereo_nn ALIAS nn
  SOURCES
    src/autograd.cc
    src/batchnorm_kernels.cc
    src/block_copy.cc
    src/blocks.cc
    src/conv_kernels.cc
    src/grad_check.cc
    src/layers.cc
    src/module.cc
    src/op_util.cc
    src/ops_conv.cc
    src/ops_elementwise.cc
    src/ops_guided.cc
    src/ops_lac.cc
    src/ops_loss.cc
    src/ops_norm.cc
    src/ops_reduce.cc
    src/ops_resample.cc
    src/ops_shape.cc
    src/ops_stereo.cc
    src/optim.cc
    src/safetensors.cc
    src/tensor.cc
    src/sum_to_shape.cc
    src/tensor_expand.cc
  DEPS stereo::base Eigen3::Eigen)
# The memory-bound op loops rely on auto-vectorisation with runtime alias checks and epilogues,
# which GCC's -O2 cost model ("very cheap") refuses; these files get -O3.
set_source_files_properties(src/ops_elementwise.cc src/ops_reduce.cc src/ops_resample.cc src/ops_shape.cc
  src/ops_stereo.cc src/ops_lac.cc src/op_util.cc src/ops_norm.cc PROPERTIES COMPILE_OPTIONS "-O3")
# The fused product-sum must round each product as Mul does: no contraction into FMAs.
set_source_files_properties(src/sum_to_shape.cc PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=off")
# GA-Net's SGA/LGA sum their terms in the official kernel's order (tools/make_ganet_reference.py
# mirrors it): no FMA contraction either.
set_source_files_properties(src/ops_guided.cc PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=off")
if(TARGET stereo_nn_kernels)
  target_link_libraries(stereo_nn PUBLIC stereo::nn_kernels)
  target_compile_definitions(stereo_nn PRIVATE STEREO_NN_HAVE_KERNELS)
endif()

# bench-nn needs both the kernels and the ops.
if(TARGET stereo_nn_kernels AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

