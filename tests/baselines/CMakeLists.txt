stereo_add_test(baselines_opencv_sgbm_test SOURCES opencv_sgbm_test.cc LIBS stereo::baselines)
