# stereo_add_library(NAME <target> ALIAS <alias> SOURCES ... DEPS ...)
#   A static library whose public headers live in <folder>/include; installed and exported.
function(stereo_add_library)
  cmake_parse_arguments(ARG "" "NAME;ALIAS" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${ARG_NAME} STATIC ${ARG_SOURCES})
  add_library(stereo::${ARG_ALIAS} ALIAS ${ARG_NAME})
  set_target_properties(${ARG_NAME} PROPERTIES EXPORT_NAME ${ARG_ALIAS})
  target_include_directories(${ARG_NAME} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(${ARG_NAME} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  install(TARGETS ${ARG_NAME} EXPORT stereoTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/include)
    install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  endif()
endfunction()

# stereo_add_test(<name> SOURCES ... LIBS ...)
#   One GoogleTest binary per test file group; tests are discovered at test time so that a
#   slow-to-start binary does not slow the build. Tests find the bundled data and ../shared/data
#   through compile definitions (and skip the shared ones when that folder is absent).
function(stereo_add_test NAME)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${NAME} ${ARG_SOURCES})
  target_link_libraries(${NAME} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${NAME} PRIVATE
    STEREO_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
    STEREO_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  gtest_discover_tests(${NAME} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60)
endfunction()

# stereo_avx2_kernel_sources(TARGET <target> SOURCES <files>...)  (in the folder that adds <target>)
#   The sources of <target> that hold STEREO_TARGET_AVX2 kernels (stereo/core/simd.h). A
#   function's target attribute only adds instruction sets to the command line's, so under
#   STEREO_NATIVE on an AVX-512 machine GCC put EVEX code (ymm16-31, mask registers, VPTERNLOG)
#   in the AVX2 kernels: the STEREO_SIMD=avx2 path of such a binary then was no AVX2 code (its
#   timings not an AVX2 machine's, and it faults where AVX-512 is missing). These files drop from
#   their baseline the instruction sets no AVX2 target has (AVX-512, GFNI, VAES, VPCLMULQDQ,
#   AVX-VNNI), as a portable build has them; their AVX-512 kernels keep those by
#   STEREO_TARGET_AVX512. tests/simd checks the objects' code (in every build).
function(stereo_avx2_kernel_sources)
  cmake_parse_arguments(ARG "" "TARGET" "SOURCES" ${ARGN})
  if(STEREO_NATIVE AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64"
     AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    set_property(SOURCE ${ARG_SOURCES} APPEND PROPERTY COMPILE_OPTIONS
      -mno-avx512f -mno-gfni -mno-vaes -mno-vpclmulqdq -mno-avxvnni)
  endif()
  set_property(GLOBAL APPEND PROPERTY STEREO_AVX2_KERNEL_TARGETS ${ARG_TARGET})
  foreach(source ${ARG_SOURCES})
    get_filename_component(name ${source} NAME)
    set_property(GLOBAL APPEND PROPERTY STEREO_AVX2_KERNEL_OBJECTS ${name})
  endforeach()
endfunction()
