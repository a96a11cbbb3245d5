# Fuzz targets. Each target is always built as a replay test over its committed corpus
# (corpus/<name>/, seeds plus every past crash input). With -DSTEREO_FUZZ=ON and clang, the real
# libFuzzer binaries fuzz_<name> are built too:
#   CXX=clang++ cmake -S . -B build-fuzz -DSTEREO_FUZZ=ON && cmake --build build-fuzz --target fuzz_pfm
#   build-fuzz/bin/fuzz_pfm -max_total_time=300 tests/fuzz/corpus/pfm
# (STEREO_FUZZ is defined in the top-level CMakeLists.txt: it instruments all libraries too.)

function(stereo_add_fuzz_target NAME)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(fuzz_replay_${NAME} fuzz_${NAME}.cc replay_main.cc)
  target_link_libraries(fuzz_replay_${NAME} PRIVATE ${ARG_LIBS})
  add_test(NAME fuzz_replay_${NAME}
           COMMAND fuzz_replay_${NAME} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${NAME})
  if(STEREO_FUZZ)
    add_executable(fuzz_${NAME} fuzz_${NAME}.cc)
    target_compile_options(fuzz_${NAME} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${NAME} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${NAME} PRIVATE ${ARG_LIBS})
  endif()
endfunction()

stereo_add_fuzz_target(json LIBS stereo::base)
stereo_add_fuzz_target(pfm LIBS stereo::core)
stereo_add_fuzz_target(png16 LIBS stereo::core)
stereo_add_fuzz_target(calib LIBS stereo::core)
if(TARGET stereo::stages)
  stereo_add_fuzz_target(spec LIBS stereo::core stereo::stages)
endif()
stereo_add_fuzz_target(safetensors LIBS stereo::nn)
stereo_add_fuzz_target(dataset_tree LIBS stereo::datasets)
