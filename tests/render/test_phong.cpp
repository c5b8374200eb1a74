// phong's gradient from the voxels (--phong-gradient voxel) against the
// independent reference: the cache's central differences voxel by voxel,
// the cache updated only when it must be and counted in the ledger. The
// images against the reference are in test_reference_agreement.cpp
// ("phong-voxel"), with their distance to the unchanged model.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <glm/glm.hpp>

#include "cache_voxels.h"
#include "gpu_fixture.h"
#include "reference/model_reference.h"
#include "render/renderer.h"
#include "streaming/memory_budget.h"

namespace svi::test {
namespace {

class Phong : public GpuTest {
protected:
    render::FrameSettings phongFrame(const sparse::Store& store, uint32_t w, uint32_t h) {
        auto fs = framed(store, illumination::phongTechnique(), w, h);
        fs.params.keepCacheValues = true;
        fs.params.phong.voxelGradient = true;
        return fs;
    }
};

// Every texel a visible sample reads, apron included, holds the opacity's
// central differences at its voxel centre (over h = 2^level level-0 voxels of
// the pool's level, through the neighbours at the brick's faces), as the
// reference takes them, and beside them the voxel's data value. At both levels.
TEST_F(Phong, GradientCacheHoldsTheReferenceDifferences) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    auto points = reference::controlPoints(tf);
    std::stable_sort(points.begin(), points.end(), [](const auto& a, const auto& b) { return a.value < b.value; });
    const reference::DenseLevels dense(*store);
    for (uint32_t level : {0u, 1u}) {
        streaming::PoolOptions po;
        po.level = level;
        render::Renderer r(ctx());
        r.setVolume(*store, tf, po);
        const auto frame = r.render(phongFrame(*store, 48, 40));
        EXPECT_GT(frame.updateSeconds, 0);
        EXPECT_EQ(frame.cacheBricks, frame.bricksResident);
        const double h = std::ldexp(1.0, int(level));
        // The fourth channel is the voxel's atlas code: data = offset + scale q.
        const auto range = store->info().valueRange;
        const auto& enc = r.pool().encoding();
        double max = 0, largest = 0, w = 0;
        const uint64_t texels = forEachCacheTexel(
            r, illumination::phongTechnique(), store->info(), 1, 4, 1,
            [&](const glm::dvec3& p, const std::array<int64_t, 3>& voxel, uint32_t m, const float* v) {
                const glm::dvec3 want = reference::opacityDifferences(dense, points, level, p, h);
                for (int a = 0; a < 3; ++a) {
                    max = std::max(max, std::abs((double(v[a]) * 65535 - 32767) / 32767 - want[a]));
                    largest = std::max(largest, std::abs(want[a]));
                }
                const double value = enc.decode(uint32_t(std::lround(double(v[3]) * enc.maxCode())));
                w = std::max(w, std::abs(value - dense.at(m, voxel[0], voxel[1], voxel[2])) / (range[1] - range[0]));
            },
            true);
        std::printf("[ figures ] phong gradient cache at level %u: %llu texels, max %.3g from the reference's "
                    "differences (largest %.3g); data value off by %.3g of the range\n",
                    level, (unsigned long long)texels, max, largest, w);
        EXPECT_GT(texels, level == 0 ? 10000u : 1000u);
        EXPECT_GT(largest, 0.1) << "the scene must have gradients";
        // unorm16 rounding of 32767 (1 + d) (1.5e-5 in d) and the transfer-function
        // table's interpolation (lao's cache, through the same table: 1.4e-5).
        EXPECT_LT(max, 1e-4);
        EXPECT_LT(w, 1e-6) << "the atlas code, exactly";
    }
}

// The cache is computed once per pool, counted in the ledger, and not kept in
// sample mode, whose image differs (the model does).
TEST_F(Phong, GradientCacheUpdatesOnlyWhenStaleAndIsAccounted) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    streaming::MemoryBudget ledger;
    streaming::PoolOptions po;
    po.memory = &ledger;
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    auto fs = phongFrame(*store, 32, 32);
    const auto first = r.render(fs);
    EXPECT_GT(first.updateSeconds, 0);
    EXPECT_GT(first.cacheBytes, 0u);
    EXPECT_GE(ledger.peakByOwner().at("phong gradient cache"), first.cacheBytes);
    const auto again = r.render(fs);
    EXPECT_EQ(again.updateSeconds, 0) << "nothing changed, nothing recomputed";
    EXPECT_EQ(again.rgba, first.rgba);
    fs.params.phong.voxelGradient = false;
    const auto sample = r.render(fs);
    EXPECT_EQ(sample.cacheBytes, 0u) << "sample mode holds no cache";
    EXPECT_NE(sample.rgba, first.rgba);
    fs.params.phong.voxelGradient = true;
    EXPECT_GT(r.render(fs).updateSeconds, 0) << "back to voxel mode: computed again";
    r.setVolume(*store, render::TransferFunction::preset("ct-bone", store->info().valueRange), po);
    const auto bone = r.render(fs);
    EXPECT_GT(bone.updateSeconds, 0) << "a new transfer function is a new cache";
}

}  // namespace
}  // namespace svi::test
