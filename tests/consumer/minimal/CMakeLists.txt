cmake_minimum_required(VERSION 3.20)
project(minimal LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(stereo 0.1 REQUIRED)
add_executable(minimal minimal.cc)
target_link_libraries(minimal PRIVATE stereo::stages)  # the built-in stages and presets
