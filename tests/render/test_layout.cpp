// shaders/shared/frame_params.h and ao_params.h compile as GLSL and C++:
// every member offset glslang reflects for the compiled shaders equals the
// C++ offsetof. glslang reflects the members a shader uses, so each member
// is looked up in a shader that uses it.
#include <gtest/gtest.h>

#include <cstddef>
#include <fstream>
#include <map>
#include <regex>
#include <string>

#include "shaders/shared/frame_params.h"
#include "shaders/shared/ao_params.h"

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

void expectOffsets(const std::string& shader, const std::map<std::string, size_t>& cpp) {
    auto glsl = reflectedOffsets(std::string(SVI_SPIRV_DIR) + "/" + shader + ".reflect.txt");
    ASSERT_FALSE(glsl.empty()) << "no reflection of " << shader << " in " << SVI_SPIRV_DIR;
    for (const auto& [name, off] : cpp) {
        auto it = glsl.find(name);
        ASSERT_NE(it, glsl.end()) << name << " not reflected by glslang in " << shader;
        EXPECT_EQ(size_t(it->second), off) << name;
    }
}

TEST(SharedLayout, FrameParamsOffsetsMatchGlslang) {
    using svi::gpu::FrameParams;
    // phong uses every member the ray caster has but pwi's phase.
    expectOffsets("raycast_phong", {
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
        {"frame.loops", offsetof(FrameParams, loops)},
        {"lights.position", offsetof(svi::gpu::Light, position)},
        {"lights.color", offsetof(svi::gpu::Light, color)},
    });
    expectOffsets("raycast_pwi", {{"frame.medium", offsetof(FrameParams, medium)}});
    // The update pass: the world distance to a point light, the levels' voxel
    // counts (the ray caster no longer reads them), and its own block.
    using svi::gpu::AoParams;
    expectOffsets("ao_update", {{"frame.indexToWorld", offsetof(FrameParams, indexToWorld)},
                                {"frame.levelDims", offsetof(FrameParams, levelDims)},
                                {"ao.ray", offsetof(AoParams, ray)},
                                {"ao.count", offsetof(AoParams, count)},
                                {"ao.light", offsetof(AoParams, light)}});
    expectOffsets("ao_update_far", {{"ao.count", offsetof(AoParams, count)}, {"ao.far", offsetof(AoParams, far)}});
    EXPECT_EQ(sizeof(FrameParams), 672u);  // glslang: FrameBlock size 672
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
