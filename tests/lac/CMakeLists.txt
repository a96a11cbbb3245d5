# The learned half of LaC: its ops, the LSP block, CSR / DSR / ConvNet refinement, the
# LaC-GwcNet network and its parity with the official implementation.
stereo_add_test(lac_ops_test SOURCES lac_ops_test.cc LIBS stereo::nn)
target_include_directories(lac_ops_test PRIVATE ${PROJECT_SOURCE_DIR}/nets/src)
stereo_add_test(lac_model_test SOURCES lac_model_test.cc LIBS stereo::nn_models)
target_compile_definitions(lac_model_test PRIVATE
  STEREO_LAC_REFERENCE_DIR="${PROJECT_SOURCE_DIR}/../shared/lac_reference")
# The parity with the official model again on the AVX2 kernels alone and on the scalar ones
# (im2col + Eigen convs, generic batch norm and exp loops).
foreach(level scalar avx2)
  gtest_discover_tests(lac_model_test TEST_PREFIX "simd_${level}." TEST_FILTER "LacReference.*"
    DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=${level}")
endforeach()
stereo_add_test(lac_recompute_test SOURCES lac_recompute_test.cc LIBS stereo::nn_models)
stereo_add_test(lac_slab_inference_test SOURCES lac_slab_inference_test.cc LIBS stereo::nn_models)
# The stage, the preset and the bridge stages need the built-in registration (apps/).
if(TARGET stereo::stages)
  stereo_add_test(lac_stage_test SOURCES lac_stage_test.cc LIBS stereo::nn_stages stereo::stages)
  stereo_add_test(lac_distribution_test SOURCES distribution_test.cc LIBS stereo::refine stereo::nn stereo::stages)
endif()
# LaC + GA-Net-deep (model) and the ganet_deep / lac_ganet stages.
stereo_add_test(lac_ganet_test SOURCES lac_ganet_test.cc LIBS stereo::nn_models)
if(TARGET stereo::stages)
  stereo_add_test(ganet_stage_test SOURCES ganet_stage_test.cc LIBS stereo::nn_stages stereo::stages)
endif()
