// Image: a sampled VkImage (1D or 3D, one format) with its own memory, view
// and a linear, clamp-to-edge sampler: what the ray caster reads through the
// texture unit (the brick atlas with texel fetches, the transfer-function
// table filtered). One image replaces the eight storage-buffer bindings the
// atlas once needed, and the switch over them that lavapipe ran on every
// voxel fetch.
//
// Between copies the image is in SHADER_READ_ONLY_OPTIMAL; copy() moves it
// to TRANSFER_DST_OPTIMAL and back around its writes.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vulkan/vulkan.h>

#include "gpu/buffer.h"
#include "gpu/context.h"

namespace svi::gpu {

class Image {
public:
    Image() = default;
    /// extent[1], extent[2] = 1 for a 1D image. Throws VulkanFailure when the
    /// device cannot sample `format` with linear filtering or refuses the image
    /// (the message names the format, the extent and the limits). `owner`: the
    /// ledger owner that accounts for its bytes (Context::allocatedByOwner).
    Image(Context& ctx, VkImageType type, VkFormat format, std::array<uint32_t, 3> extent, std::string owner);
    ~Image();
    Image(Image&&) noexcept;
    Image& operator=(Image&&) noexcept;
    Image(const Image&) = delete;
    Image& operator=(const Image&) = delete;

    /// Bytes the driver needs for such an image (rows and slices padded to
    /// its tiling); 0 when it refuses the image.
    static uint64_t requiredBytes(Context& ctx, VkImageType type, VkFormat format, std::array<uint32_t, 3> extent);

    VkImageView view() const { return view_; }
    VkSampler sampler() const { return sampler_; }
    const std::array<uint32_t, 3>& extent() const { return extent_; }
    /// Bytes of device memory the image holds (the driver's requirement).
    uint64_t bytes() const { return bytes_; }

    /// Records copies of `regions` from `src` and a barrier that makes them
    /// visible to compute-shader reads.
    void copy(VkCommandBuffer cb, const Buffer& src, std::span<const VkBufferImageCopy> regions) const;
    /// Uploads a whole 1D image (one texel after another) through a staging buffer.
    void uploadAll(std::span<const std::byte> texels);

private:
    void destroy();
    Context* ctx_ = nullptr;
    VkImage image_ = VK_NULL_HANDLE;
    VkDeviceMemory memory_ = VK_NULL_HANDLE;
    VkImageView view_ = VK_NULL_HANDLE;
    VkSampler sampler_ = VK_NULL_HANDLE;
    std::array<uint32_t, 3> extent_{0, 0, 0};
    uint64_t bytes_ = 0;
    std::string owner_;
};

}  // namespace svi::gpu
