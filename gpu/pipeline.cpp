#include "gpu/pipeline.h"

#include <algorithm>

#include "shaders/shaders.h"

namespace svi::gpu {

ComputePipeline::ComputePipeline(Context& ctx, const std::string& shaderName, std::vector<BindingSpec> bindings,
                                 std::vector<uint32_t> specialization)
    : ctx_(ctx), bindings_(std::move(bindings)), shaderName_(shaderName), specialization_(specialization) {
    auto spirv = shaders::load(shaderName);
    if (!spirv)
        throw VulkanFailure("no shader module '" + shaderName + "' (embedded: " + shaders::embeddedNames() + ")",
                            VK_ERROR_INITIALIZATION_FAILED);
    origin_ = spirv->origin;
    VkDevice dev = ctx.device();
    VkShaderModuleCreateInfo mci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    mci.codeSize = spirv->words.size() * 4;
    mci.pCode = spirv->words.data();
    check(vkCreateShaderModule(dev, &mci, nullptr, &module_), "vkCreateShaderModule");

    std::vector<VkDescriptorSetLayoutBinding> lb;
    std::vector<VkDescriptorPoolSize> sizes;
    for (const auto& b : bindings_) {
        lb.push_back({b.binding, b.type, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr});
        auto it = std::find_if(sizes.begin(), sizes.end(), [&](const auto& ps) { return ps.type == b.type; });
        if (it == sizes.end()) sizes.push_back({b.type, 1});
        else it->descriptorCount++;
    }
    VkDescriptorSetLayoutCreateInfo lci{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    lci.bindingCount = uint32_t(lb.size());
    lci.pBindings = lb.data();
    check(vkCreateDescriptorSetLayout(dev, &lci, nullptr, &setLayout_), "vkCreateDescriptorSetLayout");
    VkPipelineLayoutCreateInfo plci{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    plci.setLayoutCount = 1;
    plci.pSetLayouts = &setLayout_;
    check(vkCreatePipelineLayout(dev, &plci, nullptr, &layout_), "vkCreatePipelineLayout");

    VkComputePipelineCreateInfo cpci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    cpci.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
    cpci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    cpci.stage.module = module_;
    cpci.stage.pName = "main";
    std::vector<VkSpecializationMapEntry> entries;
    for (uint32_t i = 0; i < specialization.size(); ++i) entries.push_back({i, i * 4, 4});
    VkSpecializationInfo spec{uint32_t(entries.size()), entries.data(), specialization.size() * 4, specialization.data()};
    if (!specialization.empty()) cpci.stage.pSpecializationInfo = &spec;
    cpci.layout = layout_;
    check(vkCreateComputePipelines(dev, VK_NULL_HANDLE, 1, &cpci, nullptr, &pipeline_), "vkCreateComputePipelines");

    VkDescriptorPoolCreateInfo dpci{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dpci.maxSets = 1;
    dpci.poolSizeCount = uint32_t(sizes.size());
    dpci.pPoolSizes = sizes.data();
    check(vkCreateDescriptorPool(dev, &dpci, nullptr, &pool_), "vkCreateDescriptorPool");
    VkDescriptorSetAllocateInfo dsai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    dsai.descriptorPool = pool_;
    dsai.descriptorSetCount = 1;
    dsai.pSetLayouts = &setLayout_;
    check(vkAllocateDescriptorSets(dev, &dsai, &set_), "vkAllocateDescriptorSets");
}

ComputePipeline::~ComputePipeline() {
    VkDevice dev = ctx_.device();
    if (pool_) vkDestroyDescriptorPool(dev, pool_, nullptr);
    if (pipeline_) vkDestroyPipeline(dev, pipeline_, nullptr);
    if (layout_) vkDestroyPipelineLayout(dev, layout_, nullptr);
    if (setLayout_) vkDestroyDescriptorSetLayout(dev, setLayout_, nullptr);
    if (module_) vkDestroyShaderModule(dev, module_, nullptr);
}

void ComputePipeline::write(uint32_t binding, VkDescriptorType type, const VkDescriptorBufferInfo* buffer,
                            const VkDescriptorImageInfo* image) {
    VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    w.dstSet = set_;
    w.dstBinding = binding;
    w.descriptorCount = 1;
    w.descriptorType = type;
    w.pBufferInfo = buffer;
    w.pImageInfo = image;
    vkUpdateDescriptorSets(ctx_.device(), 1, &w, 0, nullptr);
}

void ComputePipeline::bind(uint32_t binding, const Buffer& buffer) {
    VkDescriptorType type = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    for (const auto& b : bindings_)
        if (b.binding == binding) type = b.type;
    VkDescriptorBufferInfo info{buffer.handle(), 0, VK_WHOLE_SIZE};
    write(binding, type, &info, nullptr);
}

void ComputePipeline::bind(uint32_t binding, const Image& image) {
    VkDescriptorImageInfo info{image.sampler(), image.view(), VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
    write(binding, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, nullptr, &info);
}

void ComputePipeline::dispatch(VkCommandBuffer cb, uint32_t x, uint32_t y, uint32_t z) {
    vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_);
    vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, layout_, 0, 1, &set_, 0, nullptr);
    vkCmdDispatch(cb, x, y, z);
}

ComputePipeline& Pipelines::get(Context& ctx, const std::string& shaderName, const std::vector<BindingSpec>& bindings,
                                const std::vector<uint32_t>& specialization) {
    std::string key = shaderName;
    for (uint32_t c : specialization) key += " " + std::to_string(c);
    auto& pipe = pipelines_[key];
    if (!pipe) pipe = std::make_unique<ComputePipeline>(ctx, shaderName, bindings, specialization);
    return *pipe;
}

}  // namespace svi::gpu
