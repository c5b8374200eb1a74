// Piecewise integration against the independent reference: the chained
// transmittance per voxel against shadow rays marched to the volume's exit,
// the image against the reference image with those, the closed form in a
// homogeneous medium, and what recomputes the caches and what does not.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <glm/glm.hpp>

#include "cache_voxels.h"
#include "gpu_fixture.h"
#include "reference/model_reference.h"
#include "render/renderer.h"
#include "sparse/errors.h"
#include "sparse/slab_source.h"

namespace svi::test {
namespace {

class Pwi : public GpuTest {
protected:
    render::FrameSettings frame(const sparse::Store& store, uint32_t w, uint32_t h, const std::string& light) {
        render::FrameSettings fs;
        fs.technique = &illumination::pwiTechnique();
        fs.width = w;
        fs.height = h;
        auto g = render::geometryOf(store.info());
        fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
        fs.lights = {illumination::parseLight(light)};
        fs.params.keepCacheValues = true;
        return fs;
    }

    // Every `stride`-th voxel of every cache slot against the reference's
    // transmittance to the light from the same point.
    VoxelErrors cacheAgainstShadowRays(render::Renderer& r, const reference::DenseLevels& dense,
                                       const render::TransferFunction& tf, const glm::dvec3& toLight, uint32_t stride) {
        const auto points = reference::controlPoints(tf);
        return cacheErrors(r, illumination::pwiTechnique(), dense.info(), stride,
                           [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t) {
                               return reference::transmittanceToLight(dense, points, r.pool().level(), p, toLight, 0.125);
                           });
    }
};

// In a homogeneous medium the chain is exact: T = exp(−σt d), d the distance
// to the face towards the light (segment and step boundaries on it).
TEST_F(Pwi, HomogeneousMediumHasTheClosedForm) {
    auto store = homogeneousStore(24, 0.5);
    const double alpha = 0.1;
    render::TransferFunction tf({{0, {1, 1, 1, alpha}}, {2, {1, 1, 1, alpha}}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 8, 8, "dir:0,-1,0");  // travels -y: the light is above, +y
    fs.params.pwi.step = 0.5;
    r.render(fs);
    const auto& pool = r.pool().pool();
    const uint32_t edge = pool.layout().slotEdge;
    const double sigma = -std::log(1 - alpha) / 0.5;
    for (int y : {3, 11}) {
        // Voxel (11, y, 11): brick (0, 0, 0), slot voxel (12, y + 1, 12).
        const auto values = r.cache(illumination::pwiTechnique())->values(*pool.slotOf({0, 0, 0, 0}));
        ASSERT_EQ(values.size(), size_t(edge) * edge * edge);
        const double got = values[12 + edge * (size_t(y + 1) + size_t(edge) * 12)];
        const double want = std::exp(-sigma * (23.5 - y) * 0.5);
        std::printf("[ figures ] pwi in a homogeneous medium, voxel y %d: %.6f, closed form %.6f\n", y, got, want);
        EXPECT_NEAR(got, want, 1e-4);
    }
}

// Against shadow rays marched to the exit at Δref/8, the chained cache's
// error is the cost of its segments, step and interpolation; a finer step
// cuts it. The image follows the cache.
TEST_F(Pwi, ChainsApproachTheShadowRays) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    const glm::dvec3 toLight = -glm::normalize(glm::dvec3(-0.3, -1, -0.5));
    double previous = 1e300;
    // Bounds: the measured figures (docs/rendering.md) + 25 %.
    for (auto [step, imageBound] : {std::pair{1.0, 0.042}, std::pair{0.25, 0.0105}}) {
        auto fs = frame(*store, 64, 56, "dir:-0.3,-1,-0.5");
        fs.params.pwi.step = step;
        const auto img = r.render(fs);
        EXPECT_GT(img.updateSeconds, 0);
        const auto e = cacheAgainstShadowRays(r, dense, tf, toLight, 5);
        auto scene = reference::sceneOf(tf, fs, 0, reference::Integration::Segments);
        const auto ref = reference::render(dense, scene);
        const auto ie = reference::compare(img.rgba, ref);
        std::printf("[ figures ] pwi, segment 8, step %g: cache vs shadow rays over %llu voxels rms %.3g max %.3g; "
                    "image vs reference %s\n",
                    step, (unsigned long long)e.voxels, e.rms, e.max, ie.describe().c_str());
        EXPECT_LT(e.rms, previous);
        previous = e.rms;
        EXPECT_LT(ie.worstRelativeRmse(), imageBound) << ie.describe();
    }
    EXPECT_LT(previous, 0.0165);
}

// The light and the parameters recompute the caches; the camera does not.
// One directional light only, and segments within a brick.
TEST_F(Pwi, UpdatesOnLightChangeOnly) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 16, 16, "dir:-0.3,-1,-0.5");
    const auto first = r.render(fs);
    EXPECT_GT(first.updateSeconds, 0);
    fs.camera.eye += glm::dvec3(3, 0, 0);
    EXPECT_EQ(r.render(fs).updateSeconds, 0) << "a new camera keeps the caches";
    fs.lights = {illumination::parseLight("dir:0.3,-1,-0.5")};
    EXPECT_GT(r.render(fs).updateSeconds, 0) << "a new light direction recomputes them";
    fs.lights = {illumination::parseLight("point:1,2,3")};
    EXPECT_THROW(r.render(fs), InputError);
    fs.lights = {illumination::parseLight("dir:0,-1,0")};
    fs.params.pwi.segment = 17;
    EXPECT_THROW(r.render(fs), InputError) << "a segment longer than a 16^3 brick";
}

}  // namespace
}  // namespace svi::test
