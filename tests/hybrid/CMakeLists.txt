# Hybrid pipelines: the learned_cost stage (cost formula, training volume, loss, threads), and
# the embedded weights behind the `hybrid` preset with a short rerun of their training command.
if(TARGET stereo::stages)
  stereo_add_test(learned_cost_test SOURCES learned_cost_test.cc LIBS stereo::nn_stages stereo::stages)
  target_compile_definitions(learned_cost_test PRIVATE STEREO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
if(TARGET stereo AND TARGET stereo::nn_train)
  stereo_add_test(learned_cost_train_test SOURCES learned_cost_train_test.cc LIBS stereo::core)
  target_compile_definitions(learned_cost_train_test PRIVATE STEREO_CLI_PATH="$<TARGET_FILE:stereo>"
    STEREO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(learned_cost_train_test stereo)
endif()
