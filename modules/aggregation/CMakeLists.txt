# stereo::aggregation — cost aggregation and optimisation stages (box, cbca, sgm, scanline, wta).
stereo_add_library(NAME stereo_aggregation ALIAS aggregation
  SOURCES
    src/box.cc
    src/cbca.cc
    src/cross_support.cc
    src/register.cc
    src/scanline.cc
    src/sgm.cc
    src/wta.cc
  DEPS stereo::core)
