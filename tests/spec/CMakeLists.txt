stereo_add_test(spec_test SOURCES spec_parser_test.cc spec_build_test.cc spec_file_test.cc LIBS stereo::core)
