stereo_add_test(aggregation_cross_support_test SOURCES cross_support_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_sgm_test SOURCES sgm_test.cc LIBS stereo::aggregation)
# The SGM test switches between the AVX2 and scalar sweeps through a private header.
target_include_directories(aggregation_sgm_test PRIVATE ${PROJECT_SOURCE_DIR}/modules/aggregation/src)
stereo_add_test(aggregation_box_test SOURCES box_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_wta_test SOURCES wta_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_cbca_test SOURCES cbca_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_scanline_test SOURCES scanline_test.cc LIBS stereo::aggregation)
stereo_add_test(aggregation_stages_test SOURCES stages_test.cc LIBS stereo::aggregation)
