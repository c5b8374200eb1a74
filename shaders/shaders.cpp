#include "shaders/shaders.h"

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "shaders/embedded.h"

namespace svi::shaders {

namespace {
constexpr uint32_t kSpirvMagic = 0x07230203u;

SpirvModule readFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open shader file (SVI_SHADER_DIR is set)");
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (bytes.size() < 20 || bytes.size() % 4 != 0)
        throw std::runtime_error(path + ": not a SPIR-V module (" + std::to_string(bytes.size()) + " bytes)");
    SpirvModule m;
    m.words.resize(bytes.size() / 4);
    std::memcpy(m.words.data(), bytes.data(), bytes.size());
    if (m.words[0] != kSpirvMagic) throw std::runtime_error(path + ": bad SPIR-V magic");
    m.origin = path;
    return m;
}
}  // namespace

std::optional<SpirvModule> load(const std::string& name) {
    for (size_t i = 0; i < kEmbeddedShaderCount; ++i) {
        const EmbeddedShader& s = kEmbeddedShaders[i];
        if (name != s.name) continue;
        if (const char* dir = std::getenv("SVI_SHADER_DIR"); dir && *dir)
            return readFile(std::string(dir) + "/" + name + ".spv");
        return SpirvModule{std::vector<uint32_t>(s.words, s.words + s.wordCount), "embedded"};
    }
    return std::nullopt;
}

std::string embeddedNames() {
    std::string s;
    for (size_t i = 0; i < kEmbeddedShaderCount; ++i) s += (i ? ", " : "") + std::string(kEmbeddedShaders[i].name);
    return s;
}

}  // namespace svi::shaders
