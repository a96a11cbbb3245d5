# stereo CLI (apps/): the built-in stage/preset registration (stereo::stages), the eval engine
# (stereo::eval) and the `stereo` binary. Every module is optional: the CLI builds with whatever
# module targets exist and registers their stages.

# A module is linked when its target exists and one of its sources defines its Register function
# (modules land incrementally; a target without it would not link).
function(stereo_module_has_register target function out)
  set(${out} FALSE PARENT_SCOPE)
  if(NOT TARGET ${target})
    return()
  endif()
  get_target_property(sources ${target} SOURCES)
  get_target_property(dir ${target} SOURCE_DIR)
  foreach(source ${sources})
    if(NOT IS_ABSOLUTE ${source})
      set(source ${dir}/${source})
    endif()
    if(EXISTS ${source})
      file(STRINGS ${source} hits REGEX "void ${function}\\(")
      if(hits)
        set(${out} TRUE PARENT_SCOPE)
        return()
      endif()
    endif()
  endforeach()
endfunction()

stereo_add_library(NAME stereo_stages ALIAS stages
  SOURCES builtin/src/builtin.cc
  DEPS stereo::core)
target_include_directories(stereo_stages PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/builtin/include>)
install(DIRECTORY builtin/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
foreach(pair "census;RegisterCensusStages" "aggregation;RegisterAggregationStages" "refine;RegisterRefineStages")
  list(GET pair 0 module)
  list(GET pair 1 function)
  stereo_module_has_register(stereo_${module} ${function} found)
  if(found)
    string(TOUPPER ${module} upper)
    target_link_libraries(stereo_stages PUBLIC stereo::${module})
    target_compile_definitions(stereo_stages PRIVATE STEREO_HAVE_${upper})
    message(STATUS "stereo CLI: with stage module ${module}")
  endif()
endforeach()

# The eval engine needs the dataset loaders and the metrics (part of stereo::core).
set(STEREO_HAVE_EVAL FALSE)
if(TARGET stereo::datasets AND EXISTS ${CMAKE_SOURCE_DIR}/libstereo/src/metrics/sources.cmake)
  set(STEREO_HAVE_EVAL TRUE)
  stereo_add_library(NAME stereo_eval ALIAS eval
    SOURCES eval/src/engine.cc eval/src/score.cc eval/src/submission.cc eval/src/results.cc eval/src/tables.cc
    DEPS stereo::core stereo::datasets)
  target_include_directories(stereo_eval PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/eval/include>
                                         PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/eval/src)
  install(DIRECTORY eval/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()

set(STEREO_CLI_SOURCES
  main.cc flags.cc cli_util.cc match_command.cc stages_command.cc viz_command.cc bench_command.cc)
add_executable(stereo ${STEREO_CLI_SOURCES})
target_include_directories(stereo PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(stereo PRIVATE stereo::stages stereo::core ${OpenCV_LIBS})
if(STEREO_HAVE_EVAL)
  target_sources(stereo PRIVATE eval_command.cc)
  target_link_libraries(stereo PRIVATE stereo::eval)
  target_compile_definitions(stereo PRIVATE STEREO_HAVE_EVAL)
endif()
option(STEREO_CLI_BENCH_NN "Link stereo::nn_bench into the stereo CLI for `stereo bench-nn`" ON)
if(STEREO_CLI_BENCH_NN AND TARGET stereo::nn_bench)
  target_link_libraries(stereo PRIVATE stereo::nn_bench)
  target_compile_definitions(stereo PRIVATE STEREO_HAVE_NN_KERNELS)
endif()
install(TARGETS stereo RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
