cmake_minimum_required(VERSION 3.25)
project(svi VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(SVI_BUILD_TESTS "Build the test suite" ON)
option(SVI_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(SVI_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

# Debian installs OpenVDB's find module beside its config files.
list(APPEND CMAKE_MODULE_PATH "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB")

find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(ZLIB REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
# Renderer dependencies (issue 3).
find_package(Vulkan REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_package(PNG REQUIRED)

# Warnings are an interface target so every svi target opts in the same way.
add_library(svi_warnings INTERFACE)
add_library(svi::warnings ALIAS svi_warnings)
target_compile_options(svi_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-deprecated-declarations)

if(SVI_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(sparse)
add_subdirectory(shaders)
add_subdirectory(gpu)
add_subdirectory(streaming)
add_subdirectory(illumination)
add_subdirectory(render)
add_subdirectory(tools)

if(SVI_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SVI_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
