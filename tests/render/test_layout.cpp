// shaders/shared/frame_params.h compiles as GLSL and C++: every member offset
// glslang reflects for the compiled ray-cast shader equals the C++ offsetof.
#include <gtest/gtest.h>

#include <cstddef>
#include <fstream>
#include <map>
#include <regex>
#include <string>

#include "shaders/shared/frame_params.h"

namespace {

std::map<std::string, long> reflectedOffsets(const std::string& file) {
    std::ifstream in(file);
    std::map<std::string, long> m;
    std::string line;
    std::regex re(R"(^([A-Za-z]+)\.([A-Za-z]+): offset (\d+),)");
    std::smatch s;
    while (std::getline(in, line))
        if (std::regex_search(line, s, re)) m[s[1].str() + "." + s[2].str()] = std::stol(s[3]);
    return m;
}

TEST(SharedLayout, FrameParamsOffsetsMatchGlslang) {
    using svi::gpu::FrameParams;
    const std::map<std::string, size_t> cpp = {
        {"frame.eye", offsetof(FrameParams, eye)},
        {"frame.forward", offsetof(FrameParams, forward)},
        {"frame.right", offsetof(FrameParams, right)},
        {"frame.up", offsetof(FrameParams, up)},
        {"frame.worldToIndex", offsetof(FrameParams, worldToIndex)},
        {"frame.gradientToWorld", offsetof(FrameParams, gradientToWorld)},
        {"frame.decode", offsetof(FrameParams, decode)},
        {"frame.tfMap", offsetof(FrameParams, tfMap)},
        {"frame.march", offsetof(FrameParams, march)},
        {"frame.material", offsetof(FrameParams, material)},
        {"frame.ambient", offsetof(FrameParams, ambient)},
        {"frame.image", offsetof(FrameParams, image)},
        {"frame.tile", offsetof(FrameParams, tile)},
        {"frame.volumeDims", offsetof(FrameParams, volumeDims)},
        {"frame.pageDims", offsetof(FrameParams, pageDims)},
        {"frame.atlasLayout", offsetof(FrameParams, atlasLayout)},
        {"frame.levelDims", offsetof(FrameParams, levelDims)},
        {"lights.position", offsetof(svi::gpu::Light, position)},
        {"lights.color", offsetof(svi::gpu::Light, color)},
    };
    // phong uses every member the ray caster has.
    auto glsl = reflectedOffsets(std::string(SVI_SPIRV_DIR) + "/raycast_phong.reflect.txt");
    ASSERT_FALSE(glsl.empty()) << "no reflection in " << SVI_SPIRV_DIR;
    for (const auto& [name, off] : cpp) {
        auto it = glsl.find(name);
        ASSERT_NE(it, glsl.end()) << name << " not reflected by glslang";
        EXPECT_EQ(size_t(it->second), off) << name;
    }
    EXPECT_EQ(sizeof(FrameParams), 592u);  // glslang: FrameBlock size 592
    EXPECT_EQ(sizeof(svi::gpu::Light), 32u);
}

TEST(SharedLayout, BlockSizeMatchesGlslang) {
    std::ifstream in(std::string(SVI_SPIRV_DIR) + "/raycast_phong.reflect.txt");
    std::string line;
    std::regex re(R"(^FrameBlock: .* size (\d+),)");
    std::smatch s;
    long size = -1;
    while (std::getline(in, line))
        if (std::regex_search(line, s, re)) size = std::stol(s[1]);
    EXPECT_EQ(size, long(sizeof(svi::gpu::FrameParams)));
}

}  // namespace
