stereo_add_test(refine_test
  SOURCES
    fill_test.cc
    lr_check_test.cc
    median_test.cc
    mei_test.cc
    real_data_test.cc
    speckle_test.cc
    stages_test.cc
    subpixel_enhance_test.cc
  LIBS stereo::refine)

# The lr_check, median, region voting, discontinuity and interpolate cases again with the narrower paths forced (STEREO_SIMD,
# stereo/core/simd.h), so that every form meets the reference on a machine with AVX-512.
gtest_discover_tests(refine_test TEST_PREFIX "simd_scalar." TEST_FILTER "LrCheck*:Median*:RegionVoting*:Discontinuity*:Interpolate*" DISCOVERY_MODE PRE_TEST
  DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=scalar")
gtest_discover_tests(refine_test TEST_PREFIX "simd_avx2." TEST_FILTER "Median*:RegionVoting*" DISCOVERY_MODE PRE_TEST
  DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=avx2")
