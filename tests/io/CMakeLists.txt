stereo_add_test(io_test
  SOURCES atomic_write_test.cc calib_test.cc colorize_test.cc corruption_test.cc disparity_io_test.cc image_io_test.cc pfm_test.cc
  LIBS stereo::core)
