# svi::streaming: memory budget, host brick decoding with aprons, the brick
# pool (its slots and page table, and on svi::gpu its atlas image, page-table
# buffer and upload staging), the host brick cache. Knows nothing of shading.
add_library(svi_streaming memory_budget.cpp atlas_format.cpp brick_pool.cpp device_pool.cpp brick_assembler.cpp
  host_cache.cpp lod.cpp brick_walk.cpp)
add_library(svi::streaming ALIAS svi_streaming)
target_include_directories(svi_streaming PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(svi_streaming PUBLIC svi::sparse svi::gpu Threads::Threads PRIVATE svi::warnings)
# Vulkan structs are initialised as `VkFoo info{VK_STRUCTURE_TYPE_FOO}`, the rest zeroed.
target_compile_options(svi_streaming PRIVATE -Wno-missing-field-initializers)
