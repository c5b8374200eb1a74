// SPIR-V of the compute shaders. The modules are compiled at build time and
// embedded, so the binary runs from any folder. Developer mode: when the
// environment variable SVI_SHADER_DIR names a folder, <name>.spv is read from
// there instead (the build writes them to <build>/shaders/spirv), so a shader
// can be recompiled with glslangValidator and tried without relinking.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace svi::shaders {

struct SpirvModule {
    std::vector<uint32_t> words;
    std::string origin;  // "embedded" or the file it was read from
};

/// The module called `name` (e.g. "raycast_ea"), or nothing when no such
/// module exists. Throws std::runtime_error when SVI_SHADER_DIR is set and the
/// file there is missing or not SPIR-V.
std::optional<SpirvModule> load(const std::string& name);

/// Names of the embedded modules, comma-separated (for messages).
std::string embeddedNames();

}  // namespace svi::shaders
