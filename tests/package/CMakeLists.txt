# A program outside the svi tree, built against an installed svi with
# find_package (tests/package/check.cmake installs, configures, builds, runs).
cmake_minimum_required(VERSION 3.25)
project(svi_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(svi 0.1 REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE svi::sparse svi::render)
