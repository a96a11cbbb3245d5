stereo_add_test(census_pixel_costs_test SOURCES pixel_costs_test.cc LIBS stereo::census)
stereo_add_test(census_census_costs_test SOURCES census_costs_test.cc LIBS stereo::census)
stereo_add_test(census_opencv_sgbm_test SOURCES opencv_sgbm_test.cc LIBS stereo::census)
stereo_add_test(census_real_data_test SOURCES real_data_test.cc LIBS stereo::census)

# The library's sources built again without AVX2, so the scalar fallbacks (used on CPUs without
# AVX2) are checked against the same naive references on this machine too.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  get_target_property(census_sources stereo_census SOURCES)
  list(TRANSFORM census_sources PREPEND ${PROJECT_SOURCE_DIR}/modules/census/)
  add_library(census_scalar_for_test STATIC ${census_sources})
  target_compile_options(census_scalar_for_test PRIVATE -mno-avx2)
  target_include_directories(census_scalar_for_test
    PUBLIC ${PROJECT_SOURCE_DIR}/modules/census/include
    PRIVATE ${PROJECT_SOURCE_DIR}/modules/census/src)
  target_link_libraries(census_scalar_for_test PUBLIC stereo::core)
  stereo_add_test(census_scalar_fallback_test SOURCES census_costs_test.cc pixel_costs_test.cc
    LIBS census_scalar_for_test)
endif()

# The Hamming and transform kernels with STEREO_SIMD forcing each narrower path (simd.h).
foreach(level scalar avx2)
  gtest_discover_tests(census_census_costs_test TEST_PREFIX "simd_${level}." DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=${level}")
endforeach()
