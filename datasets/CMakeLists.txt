# stereo::datasets — scene discovery and loading for the public benchmarks, synthetic pairs.
stereo_add_library(NAME stereo_datasets ALIAS datasets
  SOURCES
    src/synthetic.cc
  DEPS stereo::core)
