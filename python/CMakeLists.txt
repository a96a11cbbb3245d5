# Python bindings (pybind11): the `stereo` package, built into <build>/python/stereo so that
# PYTHONPATH=<build>/python makes `import stereo` work; `cmake --install` puts it under
# STEREO_PYTHON_INSTALL_DIR. Optional: without python3-dev or pybind11-dev the rest still builds.
# Debian's interpreter, where python3-numpy lives, unless one is chosen with -DPython3_EXECUTABLE
# (a pyenv or venv python3 earlier on PATH would otherwise win).
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 3.7 COMPONENTS Interpreter Development.Module QUIET)
if(NOT Python3_FOUND)
  message(STATUS "stereo: Python bindings disabled (no python3 development files; apt-get install python3-dev)")
  return()
endif()
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "stereo: Python bindings disabled (pybind11 not found; apt-get install pybind11-dev)")
  return()
endif()
message(STATUS "stereo: Python bindings for ${Python3_EXECUTABLE} (pybind11 ${pybind11_VERSION})")

set(STEREO_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/stereo)
pybind11_add_module(stereo_python MODULE src/module.cc src/arrays.cc)
set_target_properties(stereo_python PROPERTIES OUTPUT_NAME _stereo
  LIBRARY_OUTPUT_DIRECTORY ${STEREO_PYTHON_PACKAGE_DIR})
target_link_libraries(stereo_python PRIVATE stereo::stages stereo::eval stereo::datasets stereo::core)
# The pure-Python part of the package, copied next to the extension at build time.
add_custom_command(TARGET stereo_python POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/stereo/__init__.py
          ${STEREO_PYTHON_PACKAGE_DIR}/__init__.py)

set(STEREO_PYTHON_INSTALL_DIR
  "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages"
  CACHE STRING "where `cmake --install` puts the stereo Python package (relative to the prefix)")
install(TARGETS stereo_python LIBRARY DESTINATION ${STEREO_PYTHON_INSTALL_DIR}/stereo)
install(FILES stereo/__init__.py DESTINATION ${STEREO_PYTHON_INSTALL_DIR}/stereo)

if(STEREO_BUILD_TESTS)
  add_test(NAME python_bindings
    COMMAND ${Python3_EXECUTABLE} -m unittest discover -s ${CMAKE_CURRENT_SOURCE_DIR}/tests -p "*_test.py" -v)
  set_tests_properties(python_bindings PROPERTIES
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;STEREO_SHARED_DATA_DIR=${PROJECT_SOURCE_DIR}/../shared/data;STEREO_SOURCE_DIR=${PROJECT_SOURCE_DIR};STEREO_CLI=$<TARGET_FILE:stereo>"
    SKIP_RETURN_CODE 77 TIMEOUT 300)
  # The README's Python quick start, run from the source root exactly as printed there (needs
  # NumPy; without it the unittest suite above skips itself).
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy" RESULT_VARIABLE stereo_no_numpy
                  OUTPUT_QUIET ERROR_QUIET)
  if(stereo_no_numpy EQUAL 0)
    add_test(NAME python_readme_quickstart COMMAND ${Python3_EXECUTABLE} examples/quickstart.py
             WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(python_readme_quickstart PROPERTIES ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python"
                         PASS_REGULAR_EXPRESSION "middlebury2001/tsukuba [{]'" TIMEOUT 120)
  else()
    message(STATUS "stereo: python_readme_quickstart not registered (NumPy missing: apt-get install python3-numpy)")
  endif()
endif()
target_compile_definitions(stereo_python PRIVATE STEREO_VERSION="${PROJECT_VERSION}")
