stereo_add_test(census_pixel_costs_test SOURCES pixel_costs_test.cc LIBS stereo::census)
stereo_add_test(census_census_costs_test SOURCES census_costs_test.cc LIBS stereo::census)
stereo_add_test(census_opencv_sgbm_test SOURCES opencv_sgbm_test.cc LIBS stereo::census)
stereo_add_test(census_real_data_test SOURCES real_data_test.cc LIBS stereo::census)
