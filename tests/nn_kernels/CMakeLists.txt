# The kernels are added by nets/CMakeLists.txt; skip (rather than break the configure) without it.
if(NOT TARGET stereo::nn_kernels)
  return()
endif()
stereo_add_test(nn_kernels_conv_test SOURCES conv_test.cc LIBS stereo::nn_kernels)
stereo_add_test(nn_kernels_gemm_test SOURCES gemm_test.cc LIBS stereo::nn_kernels)
stereo_add_test(nn_kernels_bench_test SOURCES bench_test.cc LIBS stereo::nn_kernels)
