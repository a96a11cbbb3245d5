# ad / bt / grad (stereo::costs); adcensus is tested with the Census family in tests/census, whose
# scalar-fallback build also runs these tests.
stereo_add_test(costs_pixel_costs_test SOURCES pixel_costs_test.cc LIBS stereo::costs)
# The costs suite again with STEREO_SIMD forcing the narrower paths (the AD-Census digests must
# hold on every path).
foreach(level scalar avx2)
  gtest_discover_tests(costs_pixel_costs_test TEST_PREFIX "simd_${level}." DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=${level}")
endforeach()
# And with the AVX-512 adcensus row's VBMI lookup switched off (STEREO_NO_VBMI: the AVX2 form runs
# there, as on a Skylake-X).
gtest_discover_tests(costs_pixel_costs_test TEST_PREFIX "simd_novbmi." DISCOVERY_MODE PRE_TEST
  DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_NO_VBMI=1")
# The scalar-fallback build (tests/census: built without AVX2) with the runtime-dispatched
# AVX-512 paths also switched off, so that the plain scalar loops run.
if(TARGET census_scalar_fallback_test)
  gtest_discover_tests(census_scalar_fallback_test TEST_PREFIX "simd_scalar_fallback." DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=scalar")
endif()
