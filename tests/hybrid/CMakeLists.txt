# Hybrid pipelines: the learned_cost stage (cost formula, training volume, loss, threads), the
# dsr / csr stages after classical ones, and the embedded weights behind the `hybrid`, `sgm+dsr`
# and `sgm+csr` presets with short reruns of their training commands.
if(TARGET stereo::stages)
  stereo_add_test(learned_cost_test SOURCES learned_cost_test.cc LIBS stereo::nn_stages stereo::stages)
  target_compile_definitions(learned_cost_test PRIVATE STEREO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
# dsr / csr after classical stages (presets sgm+dsr, sgm+csr) and their Trainables.
if(TARGET stereo::stages AND TARGET stereo::nn_train)
  stereo_add_test(self_reassembly_stage_test SOURCES self_reassembly_stage_test.cc
    LIBS stereo::nn_stages stereo::nn_train stereo::stages)
  target_compile_definitions(self_reassembly_stage_test PRIVATE STEREO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
# Short reruns of the commands behind the embedded weights (hybrid, sgm+dsr, sgm+csr).
if(TARGET stereo AND TARGET stereo::nn_train)
  foreach(test learned_cost_train_test self_reassembly_train_test)
    stereo_add_test(${test} SOURCES ${test}.cc LIBS stereo::core)
    target_compile_definitions(${test} PRIVATE STEREO_CLI_PATH="$<TARGET_FILE:stereo>"
      STEREO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    add_dependencies(${test} stereo)
  endforeach()
endif()
