#include "gpu/context.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <sstream>

namespace svi::gpu {

const char* vkResultName(VkResult r) {
    switch (r) {
#define C(x) case x: return #x;
    C(VK_SUCCESS) C(VK_NOT_READY) C(VK_TIMEOUT) C(VK_INCOMPLETE) C(VK_ERROR_OUT_OF_HOST_MEMORY)
    C(VK_ERROR_OUT_OF_DEVICE_MEMORY) C(VK_ERROR_INITIALIZATION_FAILED) C(VK_ERROR_DEVICE_LOST)
    C(VK_ERROR_MEMORY_MAP_FAILED) C(VK_ERROR_LAYER_NOT_PRESENT) C(VK_ERROR_EXTENSION_NOT_PRESENT)
    C(VK_ERROR_FEATURE_NOT_PRESENT) C(VK_ERROR_INCOMPATIBLE_DRIVER) C(VK_ERROR_TOO_MANY_OBJECTS)
    C(VK_ERROR_FORMAT_NOT_SUPPORTED) C(VK_ERROR_FRAGMENTED_POOL) C(VK_ERROR_UNKNOWN)
#undef C
    default: return "VkResult(other)";
    }
}

std::string VkError::text() const {
    if (result == VK_SUCCESS) return message;
    return message + " (" + vkResultName(result) + ")";
}

namespace {
constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

std::string typeName(VkPhysicalDeviceType t) {
    switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete GPU";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated GPU";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual GPU";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "cpu";
    default: return "other";
    }
}

int preference(VkPhysicalDeviceType t) {
    switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 4;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 3;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 1;
    default: return 0;
    }
}

std::optional<uint32_t> computeFamily(VkPhysicalDevice pd) {
    uint32_t n = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, nullptr);
    std::vector<VkQueueFamilyProperties> q(n);
    vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, q.data());
    for (uint32_t i = 0; i < n; ++i)
        if (q[i].queueFlags & VK_QUEUE_COMPUTE_BIT) return i;
    return std::nullopt;
}

struct Instance {
    VkInstance handle = VK_NULL_HANDLE;
    VkResult result = VK_SUCCESS;
    std::string error;
};

bool layerHasExtension(const char* extension) {
    uint32_t n = 0;
    vkEnumerateInstanceExtensionProperties(kValidationLayer, &n, nullptr);
    std::vector<VkExtensionProperties> e(n);
    vkEnumerateInstanceExtensionProperties(kValidationLayer, &n, e.data());
    return std::any_of(e.begin(), e.end(), [&](const VkExtensionProperties& p) { return std::strcmp(p.extensionName, extension) == 0; });
}

Instance createInstance(const ValidationSettings& settings, VkDebugUtilsMessengerCreateInfoEXT* messenger) {
    Instance out;
    const bool validation = settings.enabled;
    if (validation) {
        uint32_t n = 0;
        vkEnumerateInstanceLayerProperties(&n, nullptr);
        std::vector<VkLayerProperties> layers(n);
        vkEnumerateInstanceLayerProperties(&n, layers.data());
        bool found = std::any_of(layers.begin(), layers.end(),
                                 [](const VkLayerProperties& l) { return std::strcmp(l.layerName, kValidationLayer) == 0; });
        if (!found) {
            out.result = VK_ERROR_LAYER_NOT_PRESENT;
            out.error = std::string("validation requested but ") + kValidationLayer +
                        " is not installed (Debian: vulkan-validationlayers)";
            return out;
        }
    }
    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = "svi";
    app.apiVersion = VK_API_VERSION_1_1;
    std::vector<const char*> layers, extensions;
    std::vector<VkValidationFeatureEnableEXT> features;
    if (settings.synchronization) features.push_back(VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT);
    if (settings.gpuAssisted) features.push_back(VK_VALIDATION_FEATURE_ENABLE_GPU_ASSISTED_EXT);
    VkValidationFeaturesEXT vf{VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT};
    if (validation) {
        layers.push_back(kValidationLayer);
        extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
        if (!features.empty()) {
            if (!layerHasExtension(VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME)) {
                out.result = VK_ERROR_EXTENSION_NOT_PRESENT;
                out.error = std::string("SVI_VALIDATION asks for validation features but ") + kValidationLayer +
                            " lacks " + VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME;
                return out;
            }
            extensions.push_back(VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);
            vf.enabledValidationFeatureCount = uint32_t(features.size());
            vf.pEnabledValidationFeatures = features.data();
            vf.pNext = messenger;
        }
    }
    VkInstanceCreateInfo ci{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    ci.pApplicationInfo = &app;
    ci.enabledLayerCount = uint32_t(layers.size());
    ci.ppEnabledLayerNames = layers.data();
    ci.enabledExtensionCount = uint32_t(extensions.size());
    ci.ppEnabledExtensionNames = extensions.data();
    if (validation) ci.pNext = features.empty() ? static_cast<void*>(messenger) : static_cast<void*>(&vf);
    out.result = vkCreateInstance(&ci, nullptr, &out.handle);
    if (out.result != VK_SUCCESS) {
        out.error = out.result == VK_ERROR_INCOMPATIBLE_DRIVER ? "no Vulkan driver is installed (vkCreateInstance)"
                                                               : "vkCreateInstance failed";
        out.handle = VK_NULL_HANDLE;
    }
    return out;
}

std::vector<DeviceReport> assess(VkInstance instance, std::vector<VkPhysicalDevice>& devices, VkResult& r) {
    uint32_t n = 0;
    r = vkEnumeratePhysicalDevices(instance, &n, nullptr);
    devices.resize(n);
    if (r == VK_SUCCESS && n) r = vkEnumeratePhysicalDevices(instance, &n, devices.data());
    std::vector<DeviceReport> reports;
    for (uint32_t i = 0; i < n; ++i) {
        VkPhysicalDeviceProperties p;
        vkGetPhysicalDeviceProperties(devices[i], &p);
        DeviceReport d;
        d.index = i;
        d.name = p.deviceName;
        d.type = typeName(p.deviceType);
        d.apiVersion = p.apiVersion;
        VkPhysicalDeviceDriverProperties drv{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
        VkPhysicalDeviceSubgroupProperties sub{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
        VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
        if (p.apiVersion >= VK_API_VERSION_1_1) {
            p2.pNext = &sub;
            if (p.apiVersion >= VK_API_VERSION_1_2) sub.pNext = &drv;
            vkGetPhysicalDeviceProperties2(devices[i], &p2);
            if (p.apiVersion >= VK_API_VERSION_1_2) d.driver = std::string(drv.driverName) + " " + drv.driverInfo;
        }
        d.suitable = true;
        if (p.apiVersion < VK_API_VERSION_1_1) {
            d.suitable = false;
            d.reason = "supports Vulkan " + std::to_string(VK_API_VERSION_MAJOR(p.apiVersion)) + "." +
                       std::to_string(VK_API_VERSION_MINOR(p.apiVersion)) + ", svi needs 1.1";
        } else if (!(sub.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT) ||
                   !(sub.supportedOperations & VK_SUBGROUP_FEATURE_VOTE_BIT)) {
            // The ray caster skips the interblock blend per subgroup (subgroupAny).
            d.suitable = false;
            d.reason = "has no subgroup vote operations in compute shaders";
        } else if (!computeFamily(devices[i])) {
            d.suitable = false;
            d.reason = "has no compute queue";
        }
        reports.push_back(d);
    }
    return reports;
}
}  // namespace

std::string DeviceReport::describe() const {
    std::ostringstream o;
    o << "[" << index << "] " << name << " (" << type << ", Vulkan " << VK_API_VERSION_MAJOR(apiVersion) << "."
      << VK_API_VERSION_MINOR(apiVersion) << "." << VK_API_VERSION_PATCH(apiVersion);
    if (!driver.empty()) o << ", " << driver;
    o << ")";
    return o.str();
}

Result<std::vector<DeviceReport>> Context::listDevices() {
    Instance inst = createInstance(ValidationSettings{}, nullptr);
    if (!inst.handle) return VkError{inst.error, inst.result, inst.result == VK_ERROR_INCOMPATIBLE_DRIVER};
    std::vector<VkPhysicalDevice> devices;
    VkResult r;
    auto reports = assess(inst.handle, devices, r);
    vkDestroyInstance(inst.handle, nullptr);
    if (r != VK_SUCCESS) return VkError{"vkEnumeratePhysicalDevices failed", r};
    return reports;
}

Result<ValidationSettings> parseValidation(const char* value) {
    ValidationSettings s;
    if (!value || !*value || std::string(value) == "0") return s;
    std::string v = value;
    size_t start = 0;
    while (start <= v.size()) {
        size_t end = v.find(',', start);
        if (end == std::string::npos) end = v.size();
        const std::string w = v.substr(start, end - start);
        if (w == "1" || w == "on" || w == "yes" || w == "true") {
        } else if (w == "fail") {
            s.failOnMessage = true;
        } else if (w == "sync") {
            s.synchronization = true;
        } else if (w == "gpu") {
            s.gpuAssisted = true;
        } else {
            return VkError{"SVI_VALIDATION=" + v + ": unknown word '" + w + "' (expected a comma-separated list of 1, fail, sync, gpu; or 0)"};
        }
        start = end + 1;
    }
    s.enabled = true;
    return s;
}

// Captured: errors, warnings (validation, performance, general) and
// information of the validation type (the layer's own findings, e.g. best
// practices and debug printf). Not captured: verbose messages, information of
// the general type alone (the loader's chatter: layers and drivers found and
// inserted), the layer's status report at vkCreateInstance (its settings
// file and enables, present in every run), and its notice that its shader
// validation cache file does not exist yet (the first run on a machine).
VKAPI_ATTR VkBool32 VKAPI_CALL Context::onMessage(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                  VkDebugUtilsMessageTypeFlagsEXT type,
                                                  const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
    auto* self = static_cast<Context*>(user);
    if (severity < VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT &&
        !(severity >= VK_DEBUG_UTILS_MESSAGE_SEVERITY_INFO_BIT_EXT && (type & ~VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT)))
        return VK_FALSE;
    if (data && data->pMessageIdName &&
        (std::strcmp(data->pMessageIdName, "UNASSIGNED-khronos-validation-createinstance-status-message") == 0 ||
         (severity < VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT &&
          std::strcmp(data->pMessageIdName, "UNASSIGNED-cache-file-error") == 0)))
        return VK_FALSE;
    std::string s = severity >= VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT     ? "error: "
                    : severity >= VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT ? "warning: "
                                                                                  : "info: ";
    s += data && data->pMessage ? data->pMessage : "(no text)";
    std::lock_guard lock(self->messagesMutex_);
    self->messages_.push_back(s);
    return VK_FALSE;
}

std::vector<std::string> Context::validationMessages() const {
    std::lock_guard lock(messagesMutex_);
    return messages_;
}

Result<std::unique_ptr<Context>> Context::create(const ContextOptions& options) {
    std::unique_ptr<Context> ctx(new Context());
    auto settings = parseValidation(std::getenv("SVI_VALIDATION"));
    if (!settings) return settings.error();
    ctx->validation_ = settings.value();
    if (options.validation) ctx->validation_.enabled = *options.validation;
    if (!ctx->validation_.enabled) ctx->validation_ = ValidationSettings{};
    VkDebugUtilsMessengerCreateInfoEXT mci{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
    mci.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_INFO_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT |
                          VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    mci.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                      VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    mci.pfnUserCallback = &Context::onMessage;
    mci.pUserData = ctx.get();
    Instance inst = createInstance(ctx->validation_, &mci);
    if (!inst.handle) return VkError{inst.error, inst.result, inst.result == VK_ERROR_INCOMPATIBLE_DRIVER};
    ctx->instance_ = inst.handle;
    if (ctx->validation_.enabled) {
        auto fn = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(ctx->instance_, "vkCreateDebugUtilsMessengerEXT"));
        if (!fn) return VkError{"vkCreateDebugUtilsMessengerEXT unavailable", VK_ERROR_EXTENSION_NOT_PRESENT};
        VkResult r = fn(ctx->instance_, &mci, nullptr, &ctx->messenger_);
        if (r != VK_SUCCESS) return VkError{"vkCreateDebugUtilsMessengerEXT failed", r};
    }

    std::vector<VkPhysicalDevice> devices;
    VkResult r;
    ctx->reports_ = assess(ctx->instance_, devices, r);
    if (r != VK_SUCCESS) return VkError{"vkEnumeratePhysicalDevices failed", r};
    if (devices.empty()) return VkError{"no Vulkan device found (install mesa-vulkan-drivers for lavapipe)", VK_SUCCESS, true};

    std::optional<uint32_t> pick;
    if (options.deviceIndex) {
        uint32_t i = *options.deviceIndex;
        if (i >= devices.size())
            return VkError{"--device " + std::to_string(i) + ": only " + std::to_string(devices.size()) +
                           " device(s) (svi render --device list)"};
        if (!ctx->reports_[i].suitable)
            return VkError{"--device " + std::to_string(i) + ": " + ctx->reports_[i].name + " " + ctx->reports_[i].reason};
        pick = i;
        for (auto& d : ctx->reports_)
            if (d.index != i && d.suitable) d.reason = "not the device asked for (--device " + std::to_string(i) + ")";
    } else {
        for (auto& d : ctx->reports_) {
            if (!d.suitable) continue;
            VkPhysicalDeviceProperties p;
            vkGetPhysicalDeviceProperties(devices[d.index], &p);
            VkPhysicalDeviceProperties pp;
            if (pick) vkGetPhysicalDeviceProperties(devices[*pick], &pp);
            if (!pick || preference(p.deviceType) > preference(pp.deviceType)) pick = d.index;
        }
        if (!pick) {
            std::string why;
            for (auto& d : ctx->reports_) why += "; " + d.describe() + " " + d.reason;
            return VkError{"no suitable Vulkan device" + why, VK_SUCCESS, true};
        }
        for (auto& d : ctx->reports_)
            if (d.index != *pick && d.suitable)
                d.reason = "a " + ctx->reports_[*pick].type + " (" + ctx->reports_[*pick].name + ") is preferred over a " + d.type;
    }
    ctx->chosen_ = ctx->reports_[*pick];
    ctx->physical_ = devices[*pick];
    vkGetPhysicalDeviceProperties(ctx->physical_, &ctx->props_);
    vkGetPhysicalDeviceMemoryProperties(ctx->physical_, &ctx->memProps_);
    VkPhysicalDeviceMaintenance3Properties m3{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_MAINTENANCE_3_PROPERTIES};
    VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
    p2.pNext = &m3;
    vkGetPhysicalDeviceProperties2(ctx->physical_, &p2);
    ctx->maxAllocation_ = m3.maxMemoryAllocationSize ? m3.maxMemoryAllocationSize : (1ull << 30);
    ctx->queueFamily_ = *computeFamily(ctx->physical_);

    float priority = 1.0f;
    VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    qci.queueFamilyIndex = ctx->queueFamily_;
    qci.queueCount = 1;
    qci.pQueuePriorities = &priority;
    VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    r = vkCreateDevice(ctx->physical_, &dci, nullptr, &ctx->device_);
    if (r != VK_SUCCESS) return VkError{"vkCreateDevice on " + ctx->chosen_.name + " failed", r};
    vkGetDeviceQueue(ctx->device_, ctx->queueFamily_, 0, &ctx->queue_);
    VkCommandPoolCreateInfo pci{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pci.queueFamilyIndex = ctx->queueFamily_;
    r = vkCreateCommandPool(ctx->device_, &pci, nullptr, &ctx->commandPool_);
    if (r != VK_SUCCESS) return VkError{"vkCreateCommandPool failed", r};
    VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    r = vkCreateFence(ctx->device_, &fci, nullptr, &ctx->fence_);
    if (r != VK_SUCCESS) return VkError{"vkCreateFence failed", r};
    ctx->creationMessages_ = ctx->validationMessages().size();
    return ctx;
}

Context::~Context() {
    if (device_) {
        vkDeviceWaitIdle(device_);
        if (fence_) vkDestroyFence(device_, fence_, nullptr);
        if (commandPool_) vkDestroyCommandPool(device_, commandPool_, nullptr);
        vkDestroyDevice(device_, nullptr);
    }
    if (messenger_) {
        auto fn = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
        if (fn) fn(instance_, messenger_, nullptr);
    }
    if (instance_) vkDestroyInstance(instance_, nullptr);
}

std::string Context::deviceDescription() const { return chosen_.describe(); }

VkResult Context::allocateMemory(const VkMemoryAllocateInfo& info, const std::string& owner, VkDeviceMemory* memory) {
    const VkResult r = vkAllocateMemory(device_, &info, nullptr, memory);
    if (r != VK_SUCCESS) return r;
    std::lock_guard lock(allocatedMutex_);
    for (Allocated* a : {&allocated_, &allocatedByOwner_[owner]}) {
        a->bytes += info.allocationSize;
        a->peakBytes = std::max(a->peakBytes, a->bytes);
        ++a->allocations;
    }
    return r;
}

void Context::freeMemory(VkDeviceMemory memory, uint64_t bytes, const std::string& owner) {
    vkFreeMemory(device_, memory, nullptr);
    std::lock_guard lock(allocatedMutex_);
    allocated_.bytes -= bytes;
    allocatedByOwner_[owner].bytes -= bytes;
}

Context::Allocated Context::allocated() const {
    std::lock_guard lock(allocatedMutex_);
    return allocated_;
}

std::map<std::string, Context::Allocated> Context::allocatedByOwner() const {
    std::lock_guard lock(allocatedMutex_);
    return allocatedByOwner_;
}

std::optional<uint32_t> Context::findMemoryType(uint32_t typeBits, VkMemoryPropertyFlags required,
                                                VkMemoryPropertyFlags preferred) const {
    std::optional<uint32_t> best;
    int bestScore = -1;
    for (uint32_t i = 0; i < memProps_.memoryTypeCount; ++i) {
        if (!(typeBits & (1u << i))) continue;
        VkMemoryPropertyFlags f = memProps_.memoryTypes[i].propertyFlags;
        if ((f & required) != required) continue;
        int score = __builtin_popcount(f & preferred);
        if (score > bestScore) { bestScore = score; best = i; }
    }
    return best;
}

void Context::submitAndWait(const std::function<void(VkCommandBuffer)>& record) {
    VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    ai.commandPool = commandPool_;
    ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    ai.commandBufferCount = 1;
    VkCommandBuffer cb;
    check(vkAllocateCommandBuffers(device_, &ai, &cb), "vkAllocateCommandBuffers");
    VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    check(vkBeginCommandBuffer(cb, &bi), "vkBeginCommandBuffer");
    record(cb);
    check(vkEndCommandBuffer(cb), "vkEndCommandBuffer");
    VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    si.commandBufferCount = 1;
    si.pCommandBuffers = &cb;
    check(vkResetFences(device_, 1, &fence_), "vkResetFences");
    check(vkQueueSubmit(queue_, 1, &si, fence_), "vkQueueSubmit");
    check(vkWaitForFences(device_, 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    vkFreeCommandBuffers(device_, commandPool_, 1, &cb);
}

}  // namespace svi::gpu
