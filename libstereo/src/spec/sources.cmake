# Pipeline specs and presets (stereo/core/spec.h).
list(APPEND STEREO_CORE_SOURCES
  src/spec/spec_error.cc
  src/spec/spec_parser.cc
  src/spec/spec_file.cc
  src/spec/mini_json.cc
  src/spec/mini_yaml.cc
  src/spec/spec_build.cc
  src/spec/presets.cc
  src/spec/spec_weights.cc)
