foreach(t tensor_test grad_check_test ops_grad_test ops_forward_test safetensors_test module_test optim_test golden_test
        op_table_test ops_guided_test tape_memory_test)
  stereo_add_test(nn_${t} SOURCES ${t}.cc LIBS stereo::nn)
endforeach()

# Fast paths of the memory-bound ops and the allocator's footprint rule (reach into nets/src).
foreach(t ops_fast_test ops_fast_elementwise_test buffer_pool_test)
  stereo_add_test(nn_${t} SOURCES ${t}.cc LIBS stereo::nn)
  target_include_directories(nn_${t} PRIVATE ${PROJECT_SOURCE_DIR}/nets/src)
endforeach()
# Batch norm's float32 loops choose their AVX2 form at run time (batchnorm_kernels_avx2.cc): its
# fast-path test again with STEREO_SIMD forcing the AVX2 form (on an AVX-512 machine) and the
# generic loops, each against the float64 path.
foreach(level scalar avx2)
  gtest_discover_tests(nn_ops_fast_test TEST_PREFIX "simd_${level}." TEST_FILTER "OpsFast.BatchNorm*"
    DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=${level}")
endforeach()

# The nets' kernel choices follow ActiveSimd() (stereo/base/simd.h): plain, then under each forced
# level and an invalid value (which must throw the classical stages' error from a conv and a
# batch norm).
stereo_add_test(nn_simd_choice_test SOURCES simd_choice_test.cc LIBS stereo::nn)
target_include_directories(nn_simd_choice_test PRIVATE ${PROJECT_SOURCE_DIR}/nets/src)
foreach(level scalar avx2 invalid)
  set(value ${level})
  if(level STREQUAL "invalid")
    set(value "avx3")
  endif()
  gtest_discover_tests(nn_simd_choice_test TEST_PREFIX "simd_${level}." DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=${value}")
endforeach()

# The exp-based ops' bits are the same on every path (softmax, the Laplacian cross-entropy): plain
# and per forced level.
stereo_add_test(nn_exp_bits_test SOURCES exp_bits_test.cc LIBS stereo::nn)
foreach(level scalar avx2)
  gtest_discover_tests(nn_exp_bits_test TEST_PREFIX "simd_${level}." DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=${level}")
endforeach()

# GANet-deep (nets/models).
foreach(t ganet_deep_test ganet_parity_test)
  stereo_add_test(nn_${t} SOURCES ${t}.cc LIBS stereo::nn_models)
endforeach()
