# Evaluation metrics with the official benchmarks' semantics (public header: stereo/core/metrics.h).
list(APPEND STEREO_CORE_SOURCES
  src/metrics/aggregate.cc
  src/metrics/evaluate.cc
  src/metrics/interpolate_background.cc
  src/metrics/masks.cc
  src/metrics/region_accumulator.cc)
