# svi::render: the ray-cast frame on the device (on svi::gpu), camera,
# transfer function, image output, and the image distances and charts of
# `svi bench`.
add_library(svi_render
  renderer.cpp
  camera.cpp transfer_function.cpp image_io.cpp
  image_compare.cpp chart.cpp bitmap_font.cpp quality.cpp progressive.cpp)
add_library(svi::render ALIAS svi_render)
target_include_directories(svi_render PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(svi_render
  PUBLIC svi::illumination svi::streaming svi::gpu svi::sparse glm::glm
  PRIVATE svi::shaders svi::warnings OpenEXR::OpenEXR PNG::PNG nlohmann_json::nlohmann_json)
# Vulkan structs are initialised as `VkFoo info{VK_STRUCTURE_TYPE_FOO}`, the rest zeroed.
target_compile_options(svi_render PRIVATE -Wno-missing-field-initializers)
