stereo_add_test(nn_kernels_conv_test SOURCES conv_test.cc LIBS stereo::nn_kernels)
stereo_add_test(nn_kernels_conv_sweep_test SOURCES conv_sweep_test.cc LIBS stereo::nn_kernels)
stereo_add_test(nn_kernels_gemm_test SOURCES gemm_test.cc LIBS stereo::nn_kernels)
# AVX-512 against AVX2 GEMMs bit for bit (runs itself again with STEREO_SIMD=avx2).
stereo_add_test(nn_kernels_gemm_isa_test SOURCES gemm_isa_test.cc LIBS stereo::nn_kernels)
# Where the CPU has AVX-512 the conv and GEMM suites run again on the AVX2 kernels alone.
foreach(suite nn_kernels_conv_test nn_kernels_conv_sweep_test nn_kernels_gemm_test)
  gtest_discover_tests(${suite} TEST_PREFIX "simd_avx2." DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "STEREO_SIMD=avx2")
endforeach()
# Replaces the global operator new to count the kernels' scratch: a binary of its own.
stereo_add_test(nn_kernels_workspace_test SOURCES workspace_test.cc LIBS stereo::nn_kernels)
# bench-nn (RunBenchNn) lives in stereo::nn_bench (nets/bench) since it also times stereo::nn ops.
stereo_add_test(nn_kernels_bench_test SOURCES bench_test.cc LIBS stereo::nn_bench)
