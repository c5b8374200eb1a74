#include "gpu/image.h"

#include <string>
#include <utility>

namespace svi::gpu {

namespace {
VkImageCreateInfo imageInfo(VkImageType type, VkFormat format, std::array<uint32_t, 3> extent) {
    VkImageCreateInfo ici{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
    ici.imageType = type;
    ici.format = format;
    ici.extent = {extent[0], extent[1], extent[2]};
    ici.mipLevels = 1;
    ici.arrayLayers = 1;
    ici.samples = VK_SAMPLE_COUNT_1_BIT;
    ici.tiling = VK_IMAGE_TILING_OPTIMAL;
    ici.usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT;
    ici.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    ici.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    return ici;
}
}  // namespace

uint64_t Image::requiredBytes(Context& ctx, VkImageType type, VkFormat format, std::array<uint32_t, 3> extent) {
    const VkImageCreateInfo ici = imageInfo(type, format, extent);
    VkImage image = VK_NULL_HANDLE;
    if (vkCreateImage(ctx.device(), &ici, nullptr, &image) != VK_SUCCESS) return 0;
    VkMemoryRequirements req;
    vkGetImageMemoryRequirements(ctx.device(), image, &req);
    vkDestroyImage(ctx.device(), image, nullptr);
    return req.size;
}

Image::Image(Context& ctx, VkImageType type, VkFormat format, std::array<uint32_t, 3> extent, std::string owner)
    : ctx_(&ctx), extent_(extent), owner_(std::move(owner)) {
    const std::string what = "a " + std::to_string(extent[0]) + "x" + std::to_string(extent[1]) + "x" +
                             std::to_string(extent[2]) + " image of format " + std::to_string(int(format));
    VkFormatProperties fp;
    vkGetPhysicalDeviceFormatProperties(ctx.physicalDevice(), format, &fp);
    const VkFormatFeatureFlags need = VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT |
                                      VK_FORMAT_FEATURE_SAMPLED_IMAGE_FILTER_LINEAR_BIT | VK_FORMAT_FEATURE_TRANSFER_DST_BIT;
    if ((fp.optimalTilingFeatures & need) != need) {
        destroy();
        throw VulkanFailure("the device cannot sample " + what + " with linear filtering", VK_ERROR_FORMAT_NOT_SUPPORTED);
    }
    const auto& lim = ctx.properties().limits;
    const uint32_t maxDim = type == VK_IMAGE_TYPE_3D ? lim.maxImageDimension3D : lim.maxImageDimension1D;
    for (uint32_t e : extent)
        if (e == 0 || e > maxDim) {
            destroy();
            throw VulkanFailure(what + " exceeds the device's image dimension limit " + std::to_string(maxDim),
                                VK_ERROR_FORMAT_NOT_SUPPORTED);
        }
    const VkImageCreateInfo ici = imageInfo(type, format, extent);
    check(vkCreateImage(ctx.device(), &ici, nullptr, &image_), "vkCreateImage");
    VkMemoryRequirements req;
    vkGetImageMemoryRequirements(ctx.device(), image_, &req);
    bytes_ = req.size;
    auto typeIndex = ctx.findMemoryType(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
    if (!typeIndex) typeIndex = ctx.findMemoryType(req.memoryTypeBits, 0);
    VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    ai.allocationSize = req.size;
    ai.memoryTypeIndex = typeIndex.value_or(0);
    VkResult r = typeIndex ? ctx.allocateMemory(ai, owner_, &memory_) : VK_ERROR_FEATURE_NOT_PRESENT;
    if (r != VK_SUCCESS) {
        destroy();
        throw VulkanFailure("vkAllocateMemory of " + std::to_string(req.size) + " bytes for " + what +
                                " (device limit per allocation " + std::to_string(ctx.maxMemoryAllocationSize()) + ")",
                            r);
    }
    check(vkBindImageMemory(ctx.device(), image_, memory_, 0), "vkBindImageMemory");

    VkImageViewCreateInfo vci{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
    vci.image = image_;
    vci.viewType = type == VK_IMAGE_TYPE_3D ? VK_IMAGE_VIEW_TYPE_3D : VK_IMAGE_VIEW_TYPE_1D;
    vci.format = format;
    vci.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    check(vkCreateImageView(ctx.device(), &vci, nullptr, &view_), "vkCreateImageView");

    // Linear within a level, clamped at the edge: the caller keeps every
    // lookup inside its slot (atlas) or its table, so the border is never read
    // except with weight 0.
    VkSamplerCreateInfo sci{VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO};
    sci.magFilter = sci.minFilter = VK_FILTER_LINEAR;
    sci.mipmapMode = VK_SAMPLER_MIPMAP_MODE_NEAREST;
    sci.addressModeU = sci.addressModeV = sci.addressModeW = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE;
    sci.maxLod = 0;
    check(vkCreateSampler(ctx.device(), &sci, nullptr, &sampler_), "vkCreateSampler");

    ctx.submitAndWait([&](VkCommandBuffer cb) {
        VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
        b.srcAccessMask = 0;
        b.dstAccessMask = VK_ACCESS_SHADER_READ_BIT;
        b.oldLayout = VK_IMAGE_LAYOUT_UNDEFINED;
        b.newLayout = VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL;
        b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.image = image_;
        b.subresourceRange = vci.subresourceRange;
        vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT,
                             VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 0, nullptr, 0,
                             nullptr, 1, &b);
    });
}

Image::~Image() { destroy(); }

void Image::destroy() {
    if (!ctx_) return;
    VkDevice dev = ctx_->device();
    if (sampler_) vkDestroySampler(dev, sampler_, nullptr);
    if (view_) vkDestroyImageView(dev, view_, nullptr);
    if (image_) vkDestroyImage(dev, image_, nullptr);
    if (memory_) ctx_->freeMemory(memory_, bytes_, owner_);
    sampler_ = VK_NULL_HANDLE;
    view_ = VK_NULL_HANDLE;
    image_ = VK_NULL_HANDLE;
    memory_ = VK_NULL_HANDLE;
    ctx_ = nullptr;
}

Image::Image(Image&& o) noexcept { *this = std::move(o); }
Image& Image::operator=(Image&& o) noexcept {
    if (this != &o) {
        destroy();
        ctx_ = std::exchange(o.ctx_, nullptr);
        image_ = std::exchange(o.image_, VK_NULL_HANDLE);
        memory_ = std::exchange(o.memory_, VK_NULL_HANDLE);
        view_ = std::exchange(o.view_, VK_NULL_HANDLE);
        sampler_ = std::exchange(o.sampler_, VK_NULL_HANDLE);
        extent_ = o.extent_;
        bytes_ = std::exchange(o.bytes_, 0);
        owner_ = std::move(o.owner_);
    }
    return *this;
}

void Image::copy(VkCommandBuffer cb, const Buffer& src, std::span<const VkBufferImageCopy> regions) const {
    if (regions.empty()) return;
    // Shader reads of earlier frames finish before the copy overwrites a
    // slot; the copy's writes are visible to the reads after it. The layout
    // changes keep the contents (oldLayout is never UNDEFINED here).
    auto transition = [&](VkImageLayout from, VkImageLayout to, VkAccessFlags srcAccess, VkAccessFlags dstAccess,
                          VkPipelineStageFlags srcStage, VkPipelineStageFlags dstStage) {
        VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
        b.srcAccessMask = srcAccess;
        b.dstAccessMask = dstAccess;
        b.oldLayout = from;
        b.newLayout = to;
        b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.image = image_;
        b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        vkCmdPipelineBarrier(cb, srcStage, dstStage, 0, 0, nullptr, 0, nullptr, 1, &b);
    };
    transition(VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_ACCESS_SHADER_READ_BIT,
               VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
    vkCmdCopyBufferToImage(cb, src.handle(), image_, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, uint32_t(regions.size()),
                           regions.data());
    transition(VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL, VK_ACCESS_TRANSFER_WRITE_BIT,
               VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
}

void Image::uploadAll(std::span<const std::byte> texels) {
    // Only small images are uploaded whole (the transfer-function table): the
    // transient copy counts with the pass parameters.
    Buffer staging(*ctx_, texels.size(), VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::Readback, kPassParameters);
    staging.upload(texels);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {extent_[0], extent_[1], extent_[2]};
    ctx_->submitAndWait([&](VkCommandBuffer cb) { copy(cb, staging, std::span(&region, 1)); });
}

}  // namespace svi::gpu
