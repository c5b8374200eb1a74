// One Vulkan context for the whole test executable, with the Khronos
// validation layer on; a test fails when the layer reported anything during it
// or while the shared context was created. Without a Vulkan device or the
// layer the GPU tests skip themselves with the reason, on stderr too; with
// SVI_REQUIRE_VULKAN=1 (tools/test.sh) they fail instead.
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "gpu/context.h"
#include "render/renderer.h"
#include "sparse/scenes.h"
#include "sparse/store.h"
#include "test_util.h"

namespace svi::test {

gpu::Context* sharedContext(std::string* whyNot = nullptr);

/// SVI_REQUIRE_VULKAN is set (and not 0): a GPU test without a device fails.
bool vulkanRequired();

/// "Suite.Name" of the running test.
std::string testName();

/// Writes actual, reference and |difference| (x 10) as EXR into a folder
/// named after the test below the temp directory; returns the folder.
std::string writeFailureImages(const std::string& testName, uint32_t w, uint32_t h, const std::vector<float>& actual,
                               const std::vector<double>& reference);

class GpuTest : public ::testing::Test {
protected:
    void SetUp() override;
    void TearDown() override;
    gpu::Context& ctx() { return *ctx_; }
    /// A generated scene converted into a store in the scratch folder.
    std::unique_ptr<sparse::Store> sceneStore(const std::string& scene, uint64_t size, uint32_t brickSize = 32);
    /// A cube of n^3 f32 voxels, all 1, with the given spacing, in 16^3 bricks.
    std::unique_ptr<sparse::Store> homogeneousStore(uint64_t n, double spacing);
    /// A w x h frame of `technique` whose camera frames the store's box.
    static render::FrameSettings framed(const sparse::Store& store, const illumination::Technique& technique, uint32_t w,
                                        uint32_t h, render::Projection projection = render::Projection::Perspective);

    gpu::Context* ctx_ = nullptr;
    size_t messagesBefore_ = 0;
    ScratchDir scratch_;
};

}  // namespace svi::test
