stereo_add_test(core_types_test SOURCES core_types_test.cc LIBS stereo::core)
