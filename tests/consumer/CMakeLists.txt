# A program outside silk's build that uses the installed package (the package test tier,
# tests/consumer/check.cmake): find_package(silk), link silk::dataio and silk::compute.
cmake_minimum_required(VERSION 3.25)
project(silk_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(silk 0.1 REQUIRED)
add_executable(silk_consumer main.cpp)
target_link_libraries(silk_consumer PRIVATE silk::dataio silk::compute)
