# svi::gpu: the Vulkan basics every compute pass needs: the context and
# device choice with reasons, results carrying the VkResult, buffers, sampled
# images, compute pipelines. No volume, no frame: render/ keeps the frame
# loop, illumination/ and streaming/ own their passes on top of this.
add_library(svi_gpu context.cpp buffer.cpp image.cpp pipeline.cpp)
add_library(svi::gpu ALIAS svi_gpu)
target_include_directories(svi_gpu PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(svi_gpu PUBLIC Vulkan::Vulkan PRIVATE svi::shaders svi::warnings)
# Vulkan structs are initialised as `VkFoo info{VK_STRUCTURE_TYPE_FOO}`, the rest zeroed.
target_compile_options(svi_gpu PRIVATE -Wno-missing-field-initializers)
