# stereo::datasets — scene discovery and loading for the public benchmarks, synthetic pairs,
# and the bundled sample scene (sample/tsukuba).
stereo_add_library(NAME stereo_datasets ALIAS datasets
  SOURCES
    src/discover.cc
    src/fs_util.cc
    src/layout_kitti.cc
    src/layout_middlebury2001.cc
    src/layout_middlebury2005.cc
    src/layout_middlebury2014.cc
    src/layout_sceneflow.cc
    src/load_scene.cc
    src/synthetic.cc
  DEPS stereo::core)
# BundledSampleDir(): the source tree's copy, else the installed one.
set(STEREO_SAMPLE_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/stereo/sample)
target_compile_definitions(stereo_datasets PRIVATE
  STEREO_DATASETS_SOURCE_SAMPLE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/sample"
  STEREO_DATASETS_INSTALL_SAMPLE_DIR="${CMAKE_INSTALL_PREFIX}/${STEREO_SAMPLE_INSTALL_DIR}")
install(DIRECTORY sample/ DESTINATION ${STEREO_SAMPLE_INSTALL_DIR})
install(PROGRAMS download_middlebury2014.sh download_kitti2012.sh download_kitti2015.sh
                 download_eth3d.sh download_sceneflow.sh
        DESTINATION ${CMAKE_INSTALL_DATADIR}/stereo/datasets)
install(FILES download_common.sh README.md DESTINATION ${CMAKE_INSTALL_DATADIR}/stereo/datasets)
