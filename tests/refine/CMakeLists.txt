stereo_add_test(refine_test
  SOURCES
    fill_test.cc
    lr_check_test.cc
    median_test.cc
    mei_test.cc
    real_data_test.cc
    speckle_test.cc
    stages_test.cc
    subpixel_enhance_test.cc
  LIBS stereo::refine)
