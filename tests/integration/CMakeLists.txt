# Integration tests: whole presets run stage by stage against the chained naive references that
# live next to each area's own tests (tests/<area>/*_reference.h).
if(TARGET stereo::stages)  # built with the apps (STEREO_BUILD_APPS)
  stereo_add_test(integration_sgm_chain_test SOURCES sgm_chain_test.cc
    LIBS stereo::stages stereo::datasets stereo::census stereo::aggregation stereo::refine)
  target_include_directories(integration_sgm_chain_test PRIVATE
    ${PROJECT_SOURCE_DIR}/tests/census
    ${PROJECT_SOURCE_DIR}/tests/aggregation
    ${PROJECT_SOURCE_DIR}/tests/refine)
  stereo_add_test(integration_fused_lr_check_test SOURCES fused_lr_check_test.cc
    LIBS stereo::stages stereo::datasets)
  # Again on the AVX2 sweeps (the scalar level skips: the kernel needs AVX2).
  gtest_discover_tests(integration_fused_lr_check_test TEST_PREFIX "simd_avx2." DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=avx2")
endif()
if(TARGET stereo_stages AND TARGET stereo_datasets)
  stereo_add_test(integration_preset_generalisation_test SOURCES preset_generalisation_test.cc
    LIBS stereo::stages stereo::datasets)
endif()
