# stereo::census — matching-cost stages (AD, BT, gradient, Census, CS-Census, AD-Census) and the
# OpenCV StereoSGBM baseline stage.
stereo_add_library(NAME stereo_census ALIAS census
  SOURCES
    src/cost_common.cc
    src/ad_cost.cc
    src/bt_cost.cc
    src/grad_cost.cc
    src/census_transform.cc
    src/hamming.cc
    src/census_cost.cc
    src/adcensus_cost.cc
    src/opencv_sgbm.cc
    src/register.cc
  DEPS stereo::core)
