# End-to-end tests of the `stereo` binary (run through popen in a temp dir) and unit tests of the
# eval engine's tables and result merging.
if(TARGET stereo AND TARGET stereo::eval)
  stereo_add_test(apps_cli_test SOURCES cli_test.cc cli_test_util.cc
                  LIBS stereo::stages stereo::datasets stereo::core)
  target_compile_definitions(apps_cli_test PRIVATE STEREO_CLI_PATH="$<TARGET_FILE:stereo>")
  add_dependencies(apps_cli_test stereo)
  stereo_add_test(apps_eval_test SOURCES eval_test.cc LIBS stereo::eval stereo::core)
  stereo_add_test(apps_eval_score_test SOURCES eval_score_test.cc LIBS stereo::eval stereo::datasets stereo::core)
  # stereo eval on ../shared/data vs the figures audited against the official devkits.
  stereo_add_test(apps_eval_golden_test SOURCES eval_golden_test.cc cli_test_util.cc
                  LIBS stereo::stages stereo::datasets stereo::core)
  target_compile_definitions(apps_eval_golden_test PRIVATE STEREO_CLI_PATH="$<TARGET_FILE:stereo>"
                             STEREO_EVAL_GOLDEN="${PROJECT_SOURCE_DIR}/tests/data/metrics/eval_golden.json")
  add_dependencies(apps_eval_golden_test stereo)
  stereo_add_test(apps_cli_fixes_test SOURCES cli_fixes_test.cc cli_test_util.cc
                  LIBS stereo::stages stereo::datasets stereo::core)
  target_compile_definitions(apps_cli_fixes_test PRIVATE STEREO_CLI_PATH="$<TARGET_FILE:stereo>"
                             STEREO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(apps_cli_fixes_test stereo)
  stereo_add_test(apps_match_api_test SOURCES match_api_test.cc LIBS stereo::stages stereo::datasets stereo::core)
  stereo_add_test(apps_stage_progress_test SOURCES stage_progress_test.cc LIBS stereo::stages stereo::datasets stereo::core)
endif()
if(TARGET stereo AND TARGET stereo::ablate)
  stereo_add_test(apps_ablate_test SOURCES ablate_test.cc cli_test_util.cc
                  LIBS stereo::ablate stereo::stages stereo::datasets stereo::core)
  target_compile_definitions(apps_ablate_test PRIVATE STEREO_CLI_PATH="$<TARGET_FILE:stereo>")
  add_dependencies(apps_ablate_test stereo)
endif()
