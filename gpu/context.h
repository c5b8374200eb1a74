// Context: the Vulkan instance, one physical device chosen with reasons for
// every device refused, its logical device, a compute queue and a command
// pool. Headless: no surface, no window.
//
// Device choice: a device must support Vulkan 1.1 and have a compute queue;
// among those a discrete GPU is preferred, then integrated, virtual, CPU
// (lavapipe). An explicit index (--device N) overrides the preference.
// Validation: SVI_VALIDATION=1 in the environment (or the option) enables
// VK_LAYER_KHRONOS_validation; every message it reports (errors, warnings and
// the layer's own information, not the loader's chatter) is kept and counted.
// SVI_VALIDATION is a comma-separated list: 1 (also on, yes, true: the layer), fail (`svi render`
// exits 1 when any message was reported), sync (synchronisation validation),
// gpu (GPU-assisted validation); any word turns the layer on, 0 turns it off.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>
#include <vulkan/vulkan.h>

#include "gpu/result.h"

namespace svi::gpu {

struct DeviceReport {
    uint32_t index = 0;
    std::string name, type, driver;
    uint32_t apiVersion = 0;
    bool suitable = false;
    std::string reason;  // why it cannot be used, or why another was preferred
    std::string describe() const;
};

/// What SVI_VALIDATION asks for (see the top of this file).
struct ValidationSettings {
    bool enabled = false;
    bool failOnMessage = false;    // fail
    bool synchronization = false;  // sync: VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT
    bool gpuAssisted = false;      // gpu: VK_VALIDATION_FEATURE_ENABLE_GPU_ASSISTED_EXT
};
/// Parses an SVI_VALIDATION value (null or empty: off); an unknown word is an error naming it.
Result<ValidationSettings> parseValidation(const char* value);

struct ContextOptions {
    std::optional<uint32_t> deviceIndex;
    std::optional<bool> validation;  // unset: SVI_VALIDATION from the environment; sync, gpu, fail always from there
};

class Context {
public:
    static Result<std::unique_ptr<Context>> create(const ContextOptions& = {});
    /// Every device the loader reports, with suitability (no logical device is created).
    static Result<std::vector<DeviceReport>> listDevices();
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    VkInstance instance() const { return instance_; }
    VkPhysicalDevice physicalDevice() const { return physical_; }
    VkDevice device() const { return device_; }
    VkQueue queue() const { return queue_; }
    const VkPhysicalDeviceProperties& properties() const { return props_; }
    /// Loop iterations one shader invocation may run in all before the
    /// driver ends its loops, silently: lavapipe's (gallivm's
    /// LP_MAX_TGSI_LOOP_ITERATIONS, shared by every loop of the shader, for
    /// a SIMD row); 0 where there is no such limit.
    uint32_t loopLimit() const {
        return std::string_view(props_.deviceName).find("llvmpipe") != std::string_view::npos ? 65535u : 0u;
    }
    const VkPhysicalDeviceMemoryProperties& memoryProperties() const { return memProps_; }
    uint64_t maxMemoryAllocationSize() const { return maxAllocation_; }
    const DeviceReport& chosen() const { return chosen_; }
    const std::vector<DeviceReport>& reports() const { return reports_; }
    /// "llvmpipe (LLVM 15.0.6, 256 bits) [cpu, Mesa 22.3.6]"
    std::string deviceDescription() const;

    /// A memory type with all of `required` (and as many of `preferred` as
    /// possible) among `typeBits`; nothing when none has `required`.
    std::optional<uint32_t> findMemoryType(uint32_t typeBits, VkMemoryPropertyFlags required,
                                           VkMemoryPropertyFlags preferred = 0) const;

    /// Device memory as vkAllocateMemory gave it (the driver's sizes), counted
    /// so that what a run really holds can be checked against the ledger that
    /// was meant to bound it. Owners are the ledger's names, or
    /// kPassParameters (gpu/buffer.h) for what no reservation holds.
    struct Allocated {
        uint64_t bytes = 0, peakBytes = 0, allocations = 0;
    };
    /// vkAllocateMemory, counted under `owner`.
    VkResult allocateMemory(const VkMemoryAllocateInfo& info, const std::string& owner, VkDeviceMemory* memory);
    /// vkFreeMemory of what allocateMemory gave `owner` (`bytes`: its allocationSize).
    void freeMemory(VkDeviceMemory memory, uint64_t bytes, const std::string& owner);
    Allocated allocated() const;
    std::map<std::string, Allocated> allocatedByOwner() const;

    /// Records commands with `record`, submits them and waits for completion.
    void submitAndWait(const std::function<void(VkCommandBuffer)>& record);

    bool validationEnabled() const { return validation_.enabled; }
    const ValidationSettings& validation() const { return validation_; }
    std::vector<std::string> validationMessages() const;
    /// How many of validationMessages() were reported before create() returned
    /// (instance, device selection, logical device, command pool).
    size_t creationMessageCount() const { return creationMessages_; }

private:
    Context() = default;
    static VKAPI_ATTR VkBool32 VKAPI_CALL onMessage(VkDebugUtilsMessageSeverityFlagBitsEXT,
                                                    VkDebugUtilsMessageTypeFlagsEXT,
                                                    const VkDebugUtilsMessengerCallbackDataEXT*, void*);

    VkInstance instance_ = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
    VkPhysicalDevice physical_ = VK_NULL_HANDLE;
    VkDevice device_ = VK_NULL_HANDLE;
    VkQueue queue_ = VK_NULL_HANDLE;
    uint32_t queueFamily_ = 0;
    VkCommandPool commandPool_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
    VkPhysicalDeviceProperties props_{};
    VkPhysicalDeviceMemoryProperties memProps_{};
    uint64_t maxAllocation_ = 0;
    DeviceReport chosen_;
    std::vector<DeviceReport> reports_;
    ValidationSettings validation_;
    size_t creationMessages_ = 0;
    mutable std::mutex allocatedMutex_;
    Allocated allocated_;
    std::map<std::string, Allocated> allocatedByOwner_;
    mutable std::mutex messagesMutex_;
    std::vector<std::string> messages_;
};

}  // namespace svi::gpu
