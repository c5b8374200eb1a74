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
set(SVI_OPENVDB_MODULE_DIR "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB")
list(APPEND CMAKE_MODULE_PATH "${SVI_OPENVDB_MODULE_DIR}")

find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
# libdeflate: CRC-32 with carry-less multiply, several times zlib's speed
# (the store checksums every brick it writes and reads).
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
# LZ4: the store writer encodes leaf buffers itself, in OpenVDB's Blosc/LZ4
# layout (sparse/blosc_leaf.h). The static library, because only it exports
# LZ4_compress_fast_extState_fastReset (LZ4_STATIC_LINKING_ONLY): the shared
# one clears a 16 KiB table for every 512-byte stream. liblz4-dev ships both.
pkg_check_modules(LZ4 REQUIRED liblz4)
find_library(LZ4_STATIC_LIBRARY NAMES liblz4.a HINTS ${LZ4_LIBRARY_DIRS} REQUIRED)
find_package(TIFF REQUIRED)
find_package(GDCM REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
# Renderer dependencies (issue 3).
find_package(Vulkan REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_package(PNG REQUIRED)

include(GNUInstallDirs)
# OpenVDB's find module turns BUILD_SHARED_LIBS on, so svi's libraries are
# shared; an installed svi finds them beside itself.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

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
add_subdirectory(python)

if(SVI_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SVI_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
# `cmake --install`: the libraries, their headers under include/svi (as the
# sources include them: "sparse/store.h"), the svi command, and a package for
# find_package(svi) with targets svi::sparse, svi::streaming, svi::gpu,
# svi::illumination, svi::render (tests/package builds against it).
set(SVI_LIBRARIES svi_sparse svi_shaders svi_gpu svi_streaming svi_illumination svi_render)
foreach(lib IN LISTS SVI_LIBRARIES ITEMS svi_warnings)
  string(REPLACE "svi_" "" short ${lib})
  set_target_properties(${lib} PROPERTIES EXPORT_NAME ${short})
endforeach()
install(TARGETS ${SVI_LIBRARIES} svi_warnings EXPORT sviTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/svi)
install(TARGETS svi RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY sparse streaming gpu illumination render shaders
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/svi FILES_MATCHING PATTERN "*.h")
set(SVI_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/svi)
install(EXPORT sviTargets NAMESPACE svi:: DESTINATION ${SVI_CMAKE_DIR})
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/sviConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/sviConfig.cmake
                              INSTALL_DESTINATION ${SVI_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/sviConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/sviConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/sviConfigVersion.cmake
        DESTINATION ${SVI_CMAKE_DIR})

# After enable_testing(): the fuzz harnesses register their corpus replays as tests.
add_subdirectory(fuzz)
