// Result types of the Vulkan set-up (vk-bootstrap style): a value or an error
// that carries the failing VkResult and a message with the values that explain it.
#pragma once

#include <stdexcept>
#include <string>
#include <utility>
#include <variant>
#include <vulkan/vulkan.h>

namespace svi::gpu {

struct VkError {
    std::string message;
    VkResult result = VK_SUCCESS;  // VK_SUCCESS when no Vulkan call failed (e.g. no suitable device)
    bool noDevice = false;         // no usable Vulkan device at all
    std::string text() const;
};

template <class T>
class Result {
public:
    Result(T value) : v_(std::move(value)) {}
    Result(VkError e) : v_(std::move(e)) {}
    bool ok() const { return v_.index() == 0; }
    explicit operator bool() const { return ok(); }
    T& value() { return std::get<0>(v_); }
    const T& value() const { return std::get<0>(v_); }
    const VkError& error() const { return std::get<1>(v_); }

private:
    std::variant<T, VkError> v_;
};

const char* vkResultName(VkResult r);

/// Thrown by host code of render/ (not set-up) when a Vulkan call fails mid-frame.
class VulkanFailure : public std::runtime_error {
public:
    VulkanFailure(const std::string& what, VkResult r) : std::runtime_error(what + ": " + vkResultName(r)), result(r) {}
    VkResult result;
};

inline void check(VkResult r, const char* what) {
    if (r != VK_SUCCESS) throw VulkanFailure(what, r);
}

}  // namespace svi::gpu
