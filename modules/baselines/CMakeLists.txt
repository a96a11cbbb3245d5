# stereo::baselines -- other libraries' matchers as stages: the OpenCV StereoSGBM baseline.
stereo_add_library(NAME stereo_baselines ALIAS baselines
  SOURCES src/opencv_sgbm.cc src/register.cc
  DEPS stereo::core stereo::support)
