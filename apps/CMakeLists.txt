# stereo CLI (apps/): the `stereo` binary and the ablation harness. The libraries it drives live
# with the library code: stereo::stages in modules/stages, stereo::eval in datasets/eval.

# The ablation harness (stereo ablate): grid, cell cache, tables. Reads configs with the core's
# private mini YAML/JSON reader (libstereo/src/spec/mini_yaml.h) rather than a second parser.
stereo_add_library(NAME stereo_ablate ALIAS ablate
  SOURCES ablate/src/config.cc ablate/src/perturb.cc ablate/src/run.cc ablate/src/tables.cc ablate/src/report.cc
          ablate/src/sampling_figure.cc
  DEPS stereo::core stereo::datasets)
target_include_directories(stereo_ablate PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/ablate/include>
                                         PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/ablate/src
                                                 ${PROJECT_SOURCE_DIR}/libstereo/src/spec)
install(DIRECTORY ablate/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

set(STEREO_CLI_SOURCES
  main.cc flags.cc cli_util.cc match_command.cc stages_command.cc viz_command.cc bench_command.cc eval_command.cc
  bench_model_command.cc complexity_command.cc network_flags.cc ablate_command.cc)
add_executable(stereo ${STEREO_CLI_SOURCES})
target_include_directories(stereo PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(stereo PRIVATE STEREO_VERSION="${PROJECT_VERSION}")
target_link_libraries(stereo PRIVATE stereo::stages stereo::eval stereo::ablate stereo::core stereo::nn_stages ${OpenCV_LIBS})
option(STEREO_CLI_BENCH_NN "Link stereo::nn_bench into the stereo CLI for `stereo bench-nn`" ON)
if(STEREO_CLI_BENCH_NN AND TARGET stereo::nn_bench)
  target_sources(stereo PRIVATE bench_nn_command.cc)
  target_link_libraries(stereo PRIVATE stereo::nn_bench)
  target_compile_definitions(stereo PRIVATE STEREO_HAVE_NN_KERNELS)
endif()
# `stereo train` / `stereo export` (nets/train).
if(TARGET stereo::nn_train)
  target_sources(stereo PRIVATE train_command.cc)
  target_link_libraries(stereo PRIVATE stereo::nn_train)
  target_compile_definitions(stereo PRIVATE STEREO_HAVE_NN_TRAIN)
endif()
install(TARGETS stereo RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
