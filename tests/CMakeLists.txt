find_package(GTest REQUIRED)
include(GoogleTest)
# One folder per area under test; each owns its CMakeLists.txt.
foreach(dir core io metrics spec census aggregation refine lsp lac nn nn_kernels datasets apps docs fuzz reliability integration train hybrid)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
