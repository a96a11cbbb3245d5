# Reliability: bad input through the `stereo` binary, determinism of every preset, tiled runs.
if(TARGET stereo::stages AND TARGET stereo::datasets)
  stereo_add_test(reliability_determinism_test SOURCES determinism_test.cc
                  LIBS stereo::stages stereo::datasets stereo::core)
  stereo_add_test(reliability_stage_ranges_test SOURCES stage_ranges_test.cc LIBS stereo::stages stereo::core)
endif()
if(TARGET stereo AND TARGET stereo::stages AND TARGET stereo::datasets)
  foreach(name tiling bad_input)
    stereo_add_test(reliability_${name}_test SOURCES ${name}_test.cc run_cli.cc
                    LIBS stereo::stages stereo::datasets stereo::core)
    target_compile_definitions(reliability_${name}_test PRIVATE STEREO_CLI_PATH="$<TARGET_FILE:stereo>")
    add_dependencies(reliability_${name}_test stereo)
  endforeach()
endif()
