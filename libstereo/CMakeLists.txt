add_subdirectory(base)

# stereo::core — core types, stage interface, registry, pipeline, I/O, metrics, pipeline specs.
set(STEREO_CORE_SOURCES
  src/cost_volume.cc
  src/did_you_mean.cc
  src/disparity_map.cc
  src/fusion.cc
  src/image.cc
  src/options.cc
  src/pipeline.cc
  src/progress.cc
  src/registry.cc
  src/tiling.cc)
# Each sub-area lists its own sources (appending to STEREO_CORE_SOURCES, paths relative to here).
include(${CMAKE_CURRENT_SOURCE_DIR}/src/io/sources.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/src/metrics/sources.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/src/spec/sources.cmake)
stereo_add_library(NAME stereo_core ALIAS core
  SOURCES ${STEREO_CORE_SOURCES}
  DEPS stereo::base ${OpenCV_LIBS})
target_include_directories(stereo_core PUBLIC ${OpenCV_INCLUDE_DIRS})
