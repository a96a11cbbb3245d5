# The README's programs are the files CI builds and runs (tests/consumer/minimal, examples/).
add_test(NAME readme_blocks_equal_files
  COMMAND ${CMAKE_COMMAND} -DREADME=${PROJECT_SOURCE_DIR}/README.md -DROOT=${PROJECT_SOURCE_DIR}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_readme.cmake)
