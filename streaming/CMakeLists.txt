# svi::streaming: memory budget, host brick decoding with aprons, the device
# brick pool's slots and page table, the host brick cache. Knows nothing of Vulkan or shading.
add_library(svi_streaming memory_budget.cpp atlas_format.cpp brick_pool.cpp brick_assembler.cpp host_cache.cpp lod.cpp brick_walk.cpp)
add_library(svi::streaming ALIAS svi_streaming)
target_include_directories(svi_streaming PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(svi_streaming PUBLIC svi::sparse Threads::Threads PRIVATE svi::warnings)
