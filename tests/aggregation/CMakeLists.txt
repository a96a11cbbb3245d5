stereo_add_test(aggregation_cross_support_test SOURCES cross_support_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_sgm_test SOURCES sgm_test.cc LIBS stereo::aggregation)
# The SGM test switches between the AVX2 and scalar sweeps through a private header.
target_include_directories(aggregation_sgm_test PRIVATE ${PROJECT_SOURCE_DIR}/modules/aggregation/src)
stereo_add_test(aggregation_fused_test SOURCES fused_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_fused_reference_test SOURCES fused_reference_test.cc LIBS stereo::aggregation stereo::census)
stereo_add_test(aggregation_packed_state_test SOURCES packed_state_test.cc LIBS stereo::aggregation)
# The fused kernel's state packing is a private header.
target_include_directories(aggregation_packed_state_test PRIVATE ${PROJECT_SOURCE_DIR}/modules/aggregation/src)
stereo_avx2_kernel_sources(TARGET aggregation_packed_state_test SOURCES packed_state_test.cc)  # it runs the AVX2 forms of that header
stereo_add_test(aggregation_growing_buffer_test SOURCES growing_buffer_test.cc LIBS stereo::aggregation)
# The fused kernel's reused buffers are a private header.
target_include_directories(aggregation_growing_buffer_test PRIVATE ${PROJECT_SOURCE_DIR}/modules/aggregation/src)
stereo_add_test(aggregation_box_test SOURCES box_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_wta_test SOURCES wta_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_wta_parts_test SOURCES wta_parts_test.cc LIBS stereo::aggregation)
target_include_directories(aggregation_wta_parts_test PRIVATE ${PROJECT_SOURCE_DIR}/modules/aggregation/src)
stereo_add_test(aggregation_cbca_test SOURCES cbca_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_scanline_test SOURCES scanline_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_stages_test SOURCES stages_test.cc LIBS stereo::aggregation)

# The library's sources built again without AVX2, so the scalar fallbacks of cbca, the cross
# arms and scanline (used on CPUs without AVX2) are checked against the same naive references.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  get_target_property(aggregation_sources stereo_aggregation SOURCES)
  list(TRANSFORM aggregation_sources PREPEND ${PROJECT_SOURCE_DIR}/modules/aggregation/)
  # The cross arms (stereo::support) too: cbca and the arms' own fallbacks.
  add_library(aggregation_scalar_for_test STATIC ${aggregation_sources}
    ${PROJECT_SOURCE_DIR}/modules/support/src/cross_arms.cc ${PROJECT_SOURCE_DIR}/modules/support/src/cross_arm_rows.cc
    ${PROJECT_SOURCE_DIR}/modules/support/src/cross_arm_bytes.cc)
  target_compile_options(aggregation_scalar_for_test PRIVATE -mno-avx2)
  target_include_directories(aggregation_scalar_for_test
    PUBLIC ${PROJECT_SOURCE_DIR}/modules/aggregation/include ${PROJECT_SOURCE_DIR}/modules/support/include
    PRIVATE ${PROJECT_SOURCE_DIR}/modules/aggregation/src)
  target_link_libraries(aggregation_scalar_for_test PUBLIC stereo::core stereo::census)
  stereo_add_test(aggregation_scalar_fallback_test
    SOURCES cbca_test.cc cross_support_test.cc scanline_test.cc
    LIBS aggregation_scalar_for_test)
endif()

# Every SIMD path against the same references on this machine: the kernel suites again with
# STEREO_SIMD forcing the narrower paths (stereo/core/simd.h). A level the CPU lacks is capped to
# what it has; the fused test's SimdLevel case says so and skips.
foreach(level scalar avx2)
  foreach(suite aggregation_sgm_test aggregation_wta_test aggregation_fused_test aggregation_fused_reference_test
                aggregation_packed_state_test)
    gtest_discover_tests(${suite} TEST_PREFIX "simd_${level}." DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "STEREO_SIMD=${level}")
  endforeach()
endforeach()

# The same suites with the 64-lane SGM sweep's AVX-512BW body (STEREO_NO_VBMI, sgm_sweep8_avx512.h)
# where the CPU would take its VBMI one: a Skylake-X's path, checked on a VBMI machine.
foreach(suite aggregation_sgm_test aggregation_fused_test aggregation_fused_reference_test aggregation_packed_state_test)
  gtest_discover_tests(${suite} TEST_PREFIX "simd_novbmi." DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "STEREO_NO_VBMI=1")
endforeach()

# cbca, scanline and the cross arms with STEREO_SIMD forcing the narrower paths (their golden
# digests and naive references must hold on every path).
foreach(level scalar avx2)
  foreach(suite aggregation_cbca_test aggregation_scanline_test aggregation_cross_support_test)
    gtest_discover_tests(${suite} TEST_PREFIX "simd_${level}." DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "STEREO_SIMD=${level}")
  endforeach()
endforeach()
# The scalar-fallback build (no AVX2) with the runtime-dispatched AVX-512 paths switched off too.
if(TARGET aggregation_scalar_fallback_test)
  gtest_discover_tests(aggregation_scalar_fallback_test TEST_PREFIX "simd_scalar_fallback." DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "STEREO_SIMD=scalar")
endif()
