stereo_add_test(core_types_test SOURCES core_types_test.cc LIBS stereo::core)
stereo_add_test(core_volume_buffer_cache_test SOURCES volume_buffer_cache_test.cc LIBS stereo::core)
stereo_add_test(core_options_schema_test SOURCES options_schema_test.cc LIBS stereo::core)
stereo_add_test(core_json_test SOURCES json_test.cc LIBS stereo::base)
