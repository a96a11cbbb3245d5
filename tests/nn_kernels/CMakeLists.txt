stereo_add_test(nn_kernels_conv_test SOURCES conv_test.cc LIBS stereo::nn_kernels)
stereo_add_test(nn_kernels_gemm_test SOURCES gemm_test.cc LIBS stereo::nn_kernels)
# Replaces the global operator new to count the kernels' scratch: a binary of its own.
stereo_add_test(nn_kernels_workspace_test SOURCES workspace_test.cc LIBS stereo::nn_kernels)
# bench-nn (RunBenchNn) lives in stereo::nn_bench (nets/bench) since it also times stereo::nn ops.
stereo_add_test(nn_kernels_bench_test SOURCES bench_test.cc LIBS stereo::nn_bench)
