cmake_minimum_required(VERSION 3.20)
project(stereo VERSION 0.1.0 LANGUAGES CXX)

# A classical-plus-learned hybrid stereo toolkit. One library target per folder:
#   stereo::core (libstereo/), stereo::support, stereo::census, stereo::costs, stereo::baselines,
#   stereo::aggregation, stereo::refine, stereo::lsp, stereo::stages (modules/), stereo::nn (nets/),
#   stereo::datasets, stereo::eval (datasets/), the `stereo` CLI (apps/), tests (tests/).

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# -O2 (not CMake's default -O3) keeps CI builds quick; hot kernels use explicit SIMD anyway.
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "" FORCE)

option(STEREO_BUILD_TESTS "Build the unit tests" ON)
option(STEREO_BUILD_APPS "Build the stereo CLI" ON)
option(STEREO_NATIVE "Compile for the build machine's CPU (-march=native)" ON)
option(STEREO_SANITIZE "Build with -fsanitize=address,undefined" OFF)
option(STEREO_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only); instruments every library" OFF)

find_program(STEREO_CCACHE ccache)
if(STEREO_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${STEREO_CCACHE})
endif()

if(STEREO_NATIVE)
  add_compile_options(-march=native)
endif()
if(STEREO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(STEREO_FUZZ)
  # Coverage guidance and sanitizers for the library code under test, not just the harnesses.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
add_compile_options(-Wall -Wextra)

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(Threads REQUIRED)

include(GNUInstallDirs)
# Every executable (the `stereo` CLI, tests, benchmarks) lands in <build>/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
include(cmake/StereoHelpers.cmake)

# Every library folder, listed: a missing one is a configure error, not a silently smaller build.
add_subdirectory(libstereo)
add_subdirectory(datasets)
add_subdirectory(modules/support)
add_subdirectory(modules/census)
add_subdirectory(modules/costs)
add_subdirectory(modules/baselines)
add_subdirectory(modules/aggregation)
add_subdirectory(modules/refine)
add_subdirectory(modules/lsp)
add_subdirectory(nets)
add_subdirectory(modules/refine/learned)
add_subdirectory(nets/models)
add_subdirectory(nets/stages)
add_subdirectory(nets/train)
add_subdirectory(modules/stages)
add_subdirectory(datasets/eval)
if(STEREO_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(STEREO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
option(STEREO_BUILD_PYTHON "Build the Python bindings (python/; needs python3-dev and pybind11-dev)" ON)
if(STEREO_BUILD_PYTHON AND STEREO_BUILD_APPS)
  add_subdirectory(python)
endif()

# Installed package: find_package(stereo) gives the imported stereo::* targets.
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/stereoConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/stereoConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/stereo)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/stereoConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(EXPORT stereoTargets NAMESPACE stereo:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/stereo)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/stereoConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/stereoConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/stereo)
