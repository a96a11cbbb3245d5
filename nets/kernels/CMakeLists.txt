# stereo::nn_kernels — fast CPU conv2d / conv3d / conv_transpose3d / GEMM kernels (bench-nn lives in
# nets/bench, which also times the non-convolution ops of stereo::nn).
stereo_add_library(NAME stereo_nn_kernels ALIAS nn_kernels
  SOURCES
    src/shapes.cc
    src/gemm.cc
    src/conv3d.cc
    src/slab_problem.cc
    src/conv_slab.cc
    src/conv_slab_weight.cc
    src/bias_gradient.cc
    src/sgemm_avx2.cc
    src/conv_api.cc
  DEPS stereo::base Eigen3::Eigen)
# Parallelism comes only from stereo::ParallelFor (fixed work split); Eigen must stay serial.
# -O3: the GEMM inner kernels are Eigen templates instantiated here, worth the extra inlining.
target_compile_definitions(stereo_nn_kernels PRIVATE EIGEN_DONT_PARALLELIZE)
target_compile_options(stereo_nn_kernels PRIVATE -O3)

# The files with AVX2 kernels (target("avx2,fma") functions): no AVX-512 in their baseline
# (StereoHelpers.cmake says why; under STEREO_NATIVE GCC had put EVEX code into the AVX2 GEMM
# blocks, slab stores and weight kernels). Their AVX-512 kernels keep it by target("avx512f").
stereo_avx2_kernel_sources(TARGET stereo_nn_kernels
  SOURCES src/sgemm_avx2.cc src/conv_slab.cc src/conv_slab_weight.cc)
