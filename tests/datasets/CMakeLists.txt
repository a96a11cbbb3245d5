stereo_add_test(datasets_synthetic_test SOURCES synthetic_test.cc LIBS stereo::datasets)
stereo_add_test(datasets_discover_test SOURCES discover_test.cc fixture_tree.cc LIBS stereo::datasets)
stereo_add_test(datasets_evaluation_conventions_test SOURCES evaluation_conventions_test.cc fixture_tree.cc
                LIBS stereo::datasets)
stereo_add_test(datasets_shared_data_test SOURCES shared_data_test.cc LIBS stereo::datasets)
stereo_add_test(datasets_scripts_test SOURCES scripts_test.cc fixture_tree.cc LIBS stereo::datasets)
target_compile_definitions(datasets_scripts_test PRIVATE
  STEREO_DATASETS_SCRIPTS_DIR="${PROJECT_SOURCE_DIR}/datasets")
target_compile_definitions(datasets_shared_data_test PRIVATE STEREO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
