# svi::illumination: techniques behind one interface, a registry by name, each
# technique's CPU reference shading. GLSL halves live in shaders/techniques/.
add_library(svi_illumination registry.cpp light.cpp ea.cpp phong.cpp)
add_library(svi::illumination ALIAS svi_illumination)
target_include_directories(svi_illumination PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(svi_illumination PUBLIC svi::streaming glm::glm PRIVATE svi::warnings)
