# Integration tests: whole presets run stage by stage against the chained naive references that
# live next to each area's own tests (tests/<area>/*_reference.h).
if(TARGET stereo::stages)  # built with the apps (STEREO_BUILD_APPS)
  stereo_add_test(integration_sgm_chain_test SOURCES sgm_chain_test.cc
    LIBS stereo::stages stereo::datasets stereo::census stereo::aggregation stereo::refine)
  target_include_directories(integration_sgm_chain_test PRIVATE
    ${PROJECT_SOURCE_DIR}/tests/census
    ${PROJECT_SOURCE_DIR}/tests/aggregation
    ${PROJECT_SOURCE_DIR}/tests/refine)
endif()
if(TARGET stereo_stages AND TARGET stereo_datasets)
  stereo_add_test(integration_preset_generalisation_test SOURCES preset_generalisation_test.cc
    LIBS stereo::stages stereo::datasets)
endif()
