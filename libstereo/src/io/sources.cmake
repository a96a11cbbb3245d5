# Official file formats (PFM, KITTI/Middlebury PNG, calib.txt), viewing aids, atomic writes.
list(APPEND STEREO_CORE_SOURCES
  src/io/calib.cc
  src/io/colorize.cc
  src/io/disparity_io.cc
  src/io/file_util.cc
  src/io/image_io.cc
  src/io/pfm.cc)
