// ComputePipeline: one compute shader with one descriptor set whose bindings
// are uniform or storage buffers or sampled images, plus the descriptor pool
// that set lives in.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>
#include <vulkan/vulkan.h>

#include "gpu/buffer.h"
#include "gpu/image.h"
#include "gpu/context.h"

namespace svi::gpu {

struct BindingSpec {
    uint32_t binding;
    VkDescriptorType type;  // UNIFORM_BUFFER, STORAGE_BUFFER or COMBINED_IMAGE_SAMPLER
};

class ComputePipeline {
public:
    /// Loads SPIR-V module `shaderName` (svi::shaders). `specialization`:
    /// values of the shader's uint/bool specialization constants 0, 1, ...
    /// (empty: the shader's defaults). Throws VulkanFailure.
    ComputePipeline(Context& ctx, const std::string& shaderName, std::vector<BindingSpec> bindings,
                    std::vector<uint32_t> specialization = {});
    ~ComputePipeline();
    ComputePipeline(const ComputePipeline&) = delete;
    ComputePipeline& operator=(const ComputePipeline&) = delete;

    void bind(uint32_t binding, const Buffer& buffer);
    void bind(uint32_t binding, const Image& image);
    void dispatch(VkCommandBuffer cb, uint32_t x, uint32_t y, uint32_t z);
    const std::string& shaderOrigin() const { return origin_; }
    const std::vector<uint32_t>& specialization() const { return specialization_; }
    const std::string& shaderName() const { return shaderName_; }

private:
    void write(uint32_t binding, VkDescriptorType type, const VkDescriptorBufferInfo* buffer,
               const VkDescriptorImageInfo* image);
    Context& ctx_;
    std::vector<BindingSpec> bindings_;
    VkShaderModule module_ = VK_NULL_HANDLE;
    VkDescriptorSetLayout setLayout_ = VK_NULL_HANDLE;
    VkPipelineLayout layout_ = VK_NULL_HANDLE;
    VkPipeline pipeline_ = VK_NULL_HANDLE;
    VkDescriptorPool pool_ = VK_NULL_HANDLE;
    VkDescriptorSet set_ = VK_NULL_HANDLE;
    std::string shaderName_, origin_;
    std::vector<uint32_t> specialization_;
};

/// Compute pipelines kept, one per shader module and specialisation: going
/// back to a setting (another shader variant a frame, a pool or a probe of
/// --quality auto asks for, then the first again) compiles nothing. A
/// compile is a fraction of a second to seconds on llvmpipe, which compiles
/// at a pipeline's first dispatch, and tens of seconds under GPU-assisted
/// validation. A pipeline's bindings are the caller's to set before each use.
class Pipelines {
public:
    ComputePipeline& get(Context& ctx, const std::string& shaderName, const std::vector<BindingSpec>& bindings,
                         const std::vector<uint32_t>& specialization = {});

private:
    std::map<std::string, std::unique_ptr<ComputePipeline>> pipelines_;
};

}  // namespace svi::gpu
