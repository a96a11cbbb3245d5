# census_costs_test also covers adcensus (stereo::costs), the Census-based combination cost.
stereo_add_test(census_census_costs_test SOURCES census_costs_test.cc LIBS stereo::census stereo::costs)
# Raw costs of both cost libraries and the OpenCV baseline on a real pair.
stereo_add_test(census_real_data_test SOURCES real_data_test.cc
  LIBS stereo::census stereo::costs stereo::baselines)

# The cost libraries' sources (census and costs) built again without AVX2, so the scalar
# fallbacks (used on CPUs without AVX2) are checked against the same naive references on this
# machine too.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  set(cost_scalar_sources)
  foreach(module census costs)
    get_target_property(module_sources stereo_${module} SOURCES)
    list(TRANSFORM module_sources PREPEND ${PROJECT_SOURCE_DIR}/modules/${module}/)
    list(APPEND cost_scalar_sources ${module_sources})
  endforeach()
  add_library(census_scalar_for_test STATIC ${cost_scalar_sources})
  target_compile_options(census_scalar_for_test PRIVATE -mno-avx2)
  target_include_directories(census_scalar_for_test
    PUBLIC ${PROJECT_SOURCE_DIR}/modules/census/include ${PROJECT_SOURCE_DIR}/modules/costs/include)
  target_link_libraries(census_scalar_for_test PUBLIC stereo::core stereo::support)
  stereo_add_test(census_scalar_fallback_test
    SOURCES census_costs_test.cc ${PROJECT_SOURCE_DIR}/tests/costs/pixel_costs_test.cc
    LIBS census_scalar_for_test)
endif()

# The Hamming and transform kernels with STEREO_SIMD forcing each narrower path (simd.h).
foreach(level scalar avx2)
  gtest_discover_tests(census_census_costs_test TEST_PREFIX "simd_${level}." DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=${level}")
endforeach()
