# A separate CMake project that uses the installed toolkit, as a user's project would:
#   cmake -S tests/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<install prefix>
# CI builds and runs it to prove the exported package config works.
cmake_minimum_required(VERSION 3.20)
project(stereo_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(stereo 0.1 REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE stereo::core)
