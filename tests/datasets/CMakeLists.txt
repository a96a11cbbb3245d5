stereo_add_test(datasets_synthetic_test SOURCES synthetic_test.cc LIBS stereo::datasets)
