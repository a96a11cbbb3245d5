stereo_add_test(metrics_test
  SOURCES aggregate_test.cc evaluate_reference_test.cc evaluate_test.cc interpolate_background_test.cc masks_test.cc
  LIBS stereo::core)
