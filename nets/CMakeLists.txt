# stereo::nn — from-scratch CNN engine: tensors, autograd, ops, modules, safetensors, optimisers.
# The convolutions run on the fast kernels of kernels/ (stereo::nn_kernels); the direct loops of
# src/conv_kernels.cc are their reference (ConvKernels::kReference).
add_subdirectory(kernels)

stereo_add_library(NAME stereo_nn ALIAS nn
  SOURCES
    src/autograd.cc
    src/batchnorm_kernels.cc
    src/batchnorm_kernels_avx2.cc
    src/block_copy.cc
    src/blocks.cc
    src/conv_kernels.cc
    src/exp_rows.cc
    src/exp_rows_avx2.cc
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
  DEPS stereo::base stereo::nn_kernels Eigen3::Eigen)
# The files with AVX2 forms chosen at run time: no AVX-512 in their baseline (StereoHelpers.cmake).
stereo_avx2_kernel_sources(TARGET stereo_nn SOURCES src/batchnorm_kernels_avx2.cc src/exp_rows_avx2.cc)
# Its scalar tails must not depend on the tuning's FMA contraction (-march=native's Zen tuning
# left `tc += g * (x - mean)` a multiply and an add, generic tuning fused it): no contraction;
# the one product the native build had fused (FinishMoments) is an explicit std::fma.
set_property(SOURCE src/batchnorm_kernels_avx2.cc APPEND PROPERTY COMPILE_OPTIONS -ffp-contract=off)
# The memory-bound op loops rely on auto-vectorisation with runtime alias checks and epilogues,
# which GCC's -O2 cost model ("very cheap") refuses; these files get -O3.
set_source_files_properties(src/ops_elementwise.cc src/ops_resample.cc src/ops_shape.cc
  src/ops_stereo.cc src/ops_lac.cc src/op_util.cc src/ops_norm.cc src/exp_rows.cc PROPERTIES COMPILE_OPTIONS "-O3")
# Softmax's row sums and its backward products must round as the portable build rounds them:
# no contraction into FMAs (-march=native had fused them, and nn_exp_bits_test's recorded bits
# then held for the native build only).
set_source_files_properties(src/ops_reduce.cc PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=off")
# The exp rows' vector forms were inlined into ops_reduce.cc (-O3) before they were chosen at run time.
set_property(SOURCE src/exp_rows_avx2.cc APPEND PROPERTY COMPILE_OPTIONS -O3)
# The fused product-sum must round each product as Mul does: no contraction into FMAs.
set_source_files_properties(src/sum_to_shape.cc PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=off")
# GA-Net's SGA/LGA sum their terms in the official kernel's order (tools/make_ganet_reference.py
# mirrors it): no FMA contraction either.
set_source_files_properties(src/ops_guided.cc PROPERTIES COMPILE_OPTIONS "-O3;-ffp-contract=off")

# bench-nn needs both the kernels and the ops.
add_subdirectory(bench)

