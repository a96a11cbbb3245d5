# stereo::eval -- the evaluation engine behind `stereo eval` and the Python bindings: pipelines x
# scenes (the dataset loaders), the official metrics (stereo::core), tables, results files,
# submission layouts.
stereo_add_library(NAME stereo_eval ALIAS eval
  SOURCES src/engine.cc src/score.cc src/submission.cc src/results.cc src/tables.cc
  DEPS stereo::core stereo::datasets)
