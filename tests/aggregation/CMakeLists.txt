stereo_add_test(aggregation_cross_support_test SOURCES cross_support_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_sgm_test SOURCES sgm_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_box_test SOURCES box_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_wta_test SOURCES wta_test.cc LIBS stereo::aggregation)
