# The objects of the files with AVX2 kernels (stereo_avx2_kernel_sources) hold no instruction an
# AVX2-only CPU (Zen 1) lacks, in this build, native or portable: only the AVX-512 kernels, which
# run when ActiveSimd() is avx512, may (--allow: their names). Needs python3 and objdump.
find_package(Python3 COMPONENTS Interpreter QUIET)
get_property(avx2_targets GLOBAL PROPERTY STEREO_AVX2_KERNEL_TARGETS)
get_property(avx2_objects GLOBAL PROPERTY STEREO_AVX2_KERNEL_OBJECTS)
if(Python3_Interpreter_FOUND AND CMAKE_OBJDUMP AND avx2_targets)
  list(REMOVE_DUPLICATES avx2_targets)
  set(object_lists)
  foreach(target ${avx2_targets})
    list(APPEND object_lists "$<TARGET_OBJECTS:${target}>")
  endforeach()
  list(JOIN avx2_objects "," only)
  add_test(NAME simd_avx2_kernels_are_avx2_code
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/non_avx2_code.py --objdump ${CMAKE_OBJDUMP}
            --allow "Avx512|Sweep8x64|ArmRow16|MedianBlock16|BuildCombs|RightRowBestChunked32|Block512|WeightKernel512|TransposeBlock16|StorePair" --only ${only}
            ${object_lists})
else()
  message(STATUS "stereo: simd_avx2_kernels_are_avx2_code not added (needs python3 and objdump)")
endif()
