// Buffer: a VkBuffer with its own memory. Device-local memory is preferred;
// when that memory is also host-visible (lavapipe, resizable-BAR GPUs) the
// buffer is written and read through a persistent mapping, otherwise
// upload()/download() go through a temporary staging buffer.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vulkan/vulkan.h>

#include "gpu/context.h"

namespace svi::gpu {

enum class MemoryUse {
    Device,    // read by shaders; written once from the host
    Readback,  // written by shaders, read by the host
};

/// Owner (Context::allocatedByOwner) of a pass's small parameter buffers:
/// uniforms, light and direction lists. No reservation accounts for them one
/// by one; whoever sizes a pool leaves kPassParameterBytes of the ledger free
/// for them (render::frameReserveBytes), and the budget tests measure that
/// they fit.
inline const std::string kPassParameters = "pass parameters";
inline constexpr uint64_t kPassParameterBytes = 1u << 20;

class Buffer {
public:
    Buffer() = default;
    /// Throws VulkanFailure when creation or allocation fails (the message
    /// names the size and the device's allocation limit). `owner`: the ledger
    /// owner that accounts for its bytes (Context::allocatedByOwner).
    Buffer(Context& ctx, uint64_t bytes, VkBufferUsageFlags usage, MemoryUse use, std::string owner);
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
    uint64_t size_ = 0, allocated_ = 0;
    std::string owner_;
    void* mapped_ = nullptr;
    bool coherent_ = true;
};

}  // namespace svi::gpu
