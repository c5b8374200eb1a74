#include "gpu/buffer.h"

#include <cstring>
#include <utility>

namespace svi::gpu {

Buffer::Buffer(Context& ctx, uint64_t bytes, VkBufferUsageFlags usage, MemoryUse use, std::string owner)
    : ctx_(&ctx), size_(bytes), owner_(std::move(owner)) {
    VkBufferCreateInfo bi{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    bi.size = bytes;
    bi.usage = usage | VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    check(vkCreateBuffer(ctx.device(), &bi, nullptr, &buffer_), "vkCreateBuffer");
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(ctx.device(), buffer_, &req);
    const VkMemoryPropertyFlags hostBits = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    std::optional<uint32_t> type;
    if (use == MemoryUse::Device) {
        type = ctx.findMemoryType(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, hostBits);
        if (!type) type = ctx.findMemoryType(req.memoryTypeBits, 0, hostBits);
    } else {
        type = ctx.findMemoryType(req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT,
                                  VK_MEMORY_PROPERTY_HOST_CACHED_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
    }
    if (!type) {
        destroy();
        throw VulkanFailure("no memory type for a buffer of " + std::to_string(bytes) + " bytes", VK_ERROR_FEATURE_NOT_PRESENT);
    }
    VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    ai.allocationSize = req.size;
    ai.memoryTypeIndex = *type;
    VkResult r = ctx.allocateMemory(ai, owner_, &memory_);
    if (r != VK_SUCCESS) {
        destroy();
        throw VulkanFailure("vkAllocateMemory of " + std::to_string(req.size) + " bytes (device limit per allocation " +
                                std::to_string(ctx.maxMemoryAllocationSize()) + ")",
                            r);
    }
    allocated_ = req.size;
    check(vkBindBufferMemory(ctx.device(), buffer_, memory_, 0), "vkBindBufferMemory");
    VkMemoryPropertyFlags flags = ctx.memoryProperties().memoryTypes[*type].propertyFlags;
    if (flags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) {
        check(vkMapMemory(ctx.device(), memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
        coherent_ = flags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    }
}

Buffer::~Buffer() { destroy(); }

void Buffer::destroy() {
    if (!ctx_) return;
    if (mapped_) vkUnmapMemory(ctx_->device(), memory_);
    if (buffer_) vkDestroyBuffer(ctx_->device(), buffer_, nullptr);
    if (memory_) ctx_->freeMemory(memory_, allocated_, owner_);
    mapped_ = nullptr;
    buffer_ = VK_NULL_HANDLE;
    memory_ = VK_NULL_HANDLE;
    ctx_ = nullptr;
}

Buffer::Buffer(Buffer&& o) noexcept { *this = std::move(o); }
Buffer& Buffer::operator=(Buffer&& o) noexcept {
    if (this != &o) {
        destroy();
        ctx_ = std::exchange(o.ctx_, nullptr);
        buffer_ = std::exchange(o.buffer_, VK_NULL_HANDLE);
        memory_ = std::exchange(o.memory_, VK_NULL_HANDLE);
        size_ = std::exchange(o.size_, 0);
        allocated_ = std::exchange(o.allocated_, 0);
        owner_ = std::move(o.owner_);
        mapped_ = std::exchange(o.mapped_, nullptr);
        coherent_ = o.coherent_;
    }
    return *this;
}

void Buffer::upload(std::span<const std::byte> data, uint64_t offset) {
    if (offset + data.size() > size_) throw std::out_of_range("Buffer::upload past the end");
    if (data.empty()) return;
    if (mapped_) {
        std::memcpy(static_cast<std::byte*>(mapped_) + offset, data.data(), data.size());
        if (!coherent_) {
            VkMappedMemoryRange range{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE, nullptr, memory_, 0, VK_WHOLE_SIZE};
            check(vkFlushMappedMemoryRanges(ctx_->device(), 1, &range), "vkFlushMappedMemoryRanges");
        }
        return;
    }
    Buffer staging(*ctx_, data.size(), VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::Readback, owner_);
    staging.upload(data);
    ctx_->submitAndWait([&](VkCommandBuffer cb) {
        VkBufferCopy copy{0, offset, data.size()};
        vkCmdCopyBuffer(cb, staging.handle(), buffer_, 1, &copy);
    });
}

void Buffer::download(std::span<std::byte> out, uint64_t offset) {
    if (offset + out.size() > size_) throw std::out_of_range("Buffer::download past the end");
    if (out.empty()) return;
    if (mapped_) {
        if (!coherent_) {
            VkMappedMemoryRange range{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE, nullptr, memory_, 0, VK_WHOLE_SIZE};
            check(vkInvalidateMappedMemoryRanges(ctx_->device(), 1, &range), "vkInvalidateMappedMemoryRanges");
        }
        std::memcpy(out.data(), static_cast<const std::byte*>(mapped_) + offset, out.size());
        return;
    }
    Buffer staging(*ctx_, out.size(), VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::Readback, owner_);
    ctx_->submitAndWait([&](VkCommandBuffer cb) {
        VkBufferCopy copy{offset, 0, out.size()};
        vkCmdCopyBuffer(cb, buffer_, staging.handle(), 1, &copy);
    });
    staging.download(out);
}

}  // namespace svi::gpu
