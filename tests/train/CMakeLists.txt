# stereo train: config reader, data (crops, augmentation, sample order), the training loop
# (loss decrease, bit-identical resume, export), and MPI data parallelism through the CLI.
stereo_add_test(train_config_test SOURCES config_test.cc data_test.cc LIBS stereo::nn_train)
if(TARGET stereo::stages)  # the apps' targets (STEREO_BUILD_APPS)
  stereo_add_test(train_loop_test SOURCES train_loop_test.cc LIBS stereo::nn_train stereo::stages)
  target_compile_definitions(train_loop_test PRIVATE STEREO_CONFIGS_DIR="${PROJECT_SOURCE_DIR}/configs")
endif()
if(TARGET stereo)
  stereo_add_test(train_cli_test SOURCES train_cli_test.cc LIBS stereo::nn_train)
  target_compile_definitions(train_cli_test PRIVATE STEREO_CLI_PATH="$<TARGET_FILE:stereo>"
    STEREO_MPIEXEC="${STEREO_MPIEXEC}" STEREO_TRAIN_HAVE_MPI=$<BOOL:${STEREO_HAVE_MPI}>)
  add_dependencies(train_cli_test stereo)
endif()
