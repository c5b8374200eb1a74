// Buffer: a VkBuffer with its own memory. Device-local memory is preferred;
// when that memory is also host-visible (lavapipe, resizable-BAR GPUs) the
// buffer is written and read through a persistent mapping, otherwise
// upload()/download() go through a temporary staging buffer.
#pragma once

#include <cstdint>
#include <span>
#include <vulkan/vulkan.h>

#include "gpu/context.h"

namespace svi::gpu {

enum class MemoryUse {
    Device,    // read by shaders; written once from the host
    Readback,  // written by shaders, read by the host
};

class Buffer {
public:
    Buffer() = default;
    /// Throws VulkanFailure when creation or allocation fails (the message
    /// names the size and the device's allocation limit).
    Buffer(Context& ctx, uint64_t bytes, VkBufferUsageFlags usage, MemoryUse use);
    ~Buffer();
    Buffer(Buffer&&) noexcept;
    Buffer& operator=(Buffer&&) noexcept;
    Buffer(const Buffer&) = delete;
    Buffer& operator=(const Buffer&) = delete;

    VkBuffer handle() const { return buffer_; }
    uint64_t size() const { return size_; }
    bool hostVisible() const { return mapped_ != nullptr; }

    void upload(std::span<const std::byte> data, uint64_t offset = 0);
    void download(std::span<std::byte> out, uint64_t offset = 0);

private:
    void destroy();
    Context* ctx_ = nullptr;
    VkBuffer buffer_ = VK_NULL_HANDLE;
    VkDeviceMemory memory_ = VK_NULL_HANDLE;
    uint64_t size_ = 0;
    void* mapped_ = nullptr;
    bool coherent_ = true;
};

}  // namespace svi::gpu
