# svi::illumination: techniques behind one interface and a registry by name;
# a technique with a cache owns its update passes (on svi::gpu). GLSL halves
# live in shaders/techniques/ (shading) and shaders/ (update passes).
add_library(svi_illumination registry.cpp light.cpp ea.cpp phong.cpp cache_file.cpp slot_cache.cpp lao.cpp pwi.cpp path.cpp
  spherical_harmonics.cpp sh.cpp)
add_library(svi::illumination ALIAS svi_illumination)
target_include_directories(svi_illumination PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(svi_illumination PUBLIC svi::streaming svi::gpu glm::glm PRIVATE svi::warnings PkgConfig::DEFLATE)
