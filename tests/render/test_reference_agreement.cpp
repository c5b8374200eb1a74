// The renderer against the independent reference (tests/reference/): per
// technique, scene, spacing and level, per channel, at both of the
// reference's integrators. Matched (the documented segment discretisation)
// isolates implementation error and is held to kMatchedTolerance; converged
// (the model's integral) is the renderer's whole error at the default step
// and is held to the figure docs/rendering.md states.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <glm/glm.hpp>

#include "gpu_fixture.h"
#include "reference/model_reference.h"
#include "render/renderer.h"
#include "sparse/slab_source.h"

namespace svi::test {
namespace {

using reference::Integration;

// Relative RMSE per channel against the matched reference.
constexpr double kMatchedTolerance = 1e-3;

struct Case {
    const char* scene;
    const char* technique;
    uint32_t level;
    double convergedTolerance;  // worst channel against the converged integral (docs/rendering.md)
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.technique << " on " << c.scene << " at level " << c.level; }

std::string caseName(const ::testing::TestParamInfo<Case>& p) {
    std::string s = std::string(p.param.scene) + "_" + p.param.technique + "_L" + std::to_string(p.param.level);
    for (char& c : s)
        if (c == '-') c = '_';
    return s;
}

class ReferenceAgreement : public GpuTest, public ::testing::WithParamInterface<Case> {
protected:
    // A generated scene with its own spacing and origin: written through a
    // memory source so the store carries them.
    std::unique_ptr<sparse::Store> placedScene(const std::string& scene, uint64_t size, uint32_t brickSize,
                                               sparse::Vec3d spacing, sparse::Vec3d origin,
                                               std::array<sparse::Vec3d, 3> axes = {{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}) {
        auto src = sparse::makeScene(scene, size);
        sparse::VolumeInfo vi = src->info();
        std::vector<std::byte> voxels(sparse::voxelCount(vi.dims) * sparse::bytesOf(vi.type));
        src->readSlices(vi.dims[2], voxels);
        vi.spacing = spacing;
        vi.origin = origin;
        vi.axes = axes;
        auto placed = sparse::memorySource(vi, voxels);
        const std::string path = scratch_.file(scene + "-placed.vdb");
        sparse::WriteOptions wo;
        wo.brickSize = brickSize;
        sparse::writeStore(*placed, path, wo);
        return sparse::Store::open(path);
    }

    std::unique_ptr<sparse::Store> storeFor(const std::string& scene) {
        if (scene == "phantom") return sceneStore("phantom", 48, 16);
        // The 32^3 phantom at one end of 128 x 64 x 64 voxels of empty
        // space: half the bricks are invisible, so rays skip.
        if (scene == "sparse") {
            auto src = sparse::makeScene("phantom", 32);
            sparse::VolumeInfo vi = src->info();
            std::vector<std::byte> head(sparse::voxelCount(vi.dims) * sparse::bytesOf(vi.type));
            src->readSlices(vi.dims[2], head);
            const size_t bytes = sparse::bytesOf(vi.type);
            vi.dims = {128, 64, 64};
            std::vector<std::byte> v(sparse::voxelCount(vi.dims) * bytes);
            for (size_t z = 0; z < 32; ++z)
                for (size_t y = 0; y < 32; ++y)
                    std::memcpy(&v[((z + 16) * 64 * 128 + (y + 16) * 128 + 4) * bytes], &head[(z * 32 * 32 + y * 32) * bytes],
                                32 * bytes);
            auto placed = sparse::memorySource(vi, v);
            sparse::WriteOptions wo;
            wo.brickSize = 16;
            sparse::writeStore(*placed, scratch_.file("sparse.vdb"), wo);
            return sparse::Store::open(scratch_.file("sparse.vdb"));
        }
        // A rotated index-to-world map (37° about (1,2,3)) and a mirrored,
        // permuted one (i -> −x, j -> +z, k -> −y): a wrong inverse map, a
        // gradient not taken through A^-T or a mirror image shows here.
        if (scene.starts_with("lobb-rotated")) {
            const glm::dvec3 u = glm::normalize(glm::dvec3(1, 2, 3));
            const double c = std::cos(37 * M_PI / 180), s = std::sin(37 * M_PI / 180);
            std::array<sparse::Vec3d, 3> axes;
            for (int a = 0; a < 3; ++a) {
                glm::dvec3 e(0);
                e[a] = 1;
                const glm::dvec3 r = e * c + glm::cross(u, e) * s + u * glm::dot(u, e) * (1 - c);  // Rodrigues
                axes[a] = {r.x, r.y, r.z};
            }
            return placedScene("marschner-lobb", 40, 16, {0.7, 1.1, 1.6}, {-12.5, 3.25, 40}, axes);
        }
        if (scene.starts_with("lobb-flipped"))
            return placedScene("marschner-lobb", 40, 16, {0.7, 1.1, 1.6}, {-12.5, 3.25, 40},
                               {{{-1, 0, 0}, {0, 0, 1}, {0, -1, 0}}});
        // Anisotropic, non-unit spacing and an origin away from 0: errors in
        // Δref, in the spacing divisions or in gradient scaling show here.
        return placedScene("marschner-lobb", 40, 16, {0.7, 1.1, 1.6}, {-12.5, 3.25, 40});
    }
};

TEST_P(ReferenceAgreement, PerChannel) {
    const Case& c = GetParam();
    auto store = storeFor(c.scene);
    ASSERT_GT(store->info().levels.size(), c.level);
    const std::string scene = c.scene;
    auto tf = render::TransferFunction::preset(scene == "phantom" || scene == "sparse" ? "ct-soft" : "ct-bone",
                                               store->info().valueRange);

    render::FrameSettings fs;
    // "phong-voxel": phong with its gradient from the voxels (--phong-gradient voxel).
    const bool voxelGradient = std::string(c.technique) == "phong-voxel";
    fs.technique = &illumination::findTechnique(voxelGradient ? "phong" : c.technique);
    fs.params.phong.voxelGradient = voxelGradient;
    fs.width = 80;
    fs.height = 72;
    auto g = render::geometryOf(store->info());
    const bool ortho = scene.ends_with("ortho");
    fs.camera = render::frameBox(g.boxMin, g.boxMax, ortho ? render::Projection::Orthographic : render::Projection::Perspective);
    if (scene != "phantom")
        fs.lights = {illumination::parseLight("dir:0.3,-1,-0.5"), illumination::parseLight("point:40,60,90:0.5")};

    streaming::PoolOptions po;
    po.level = c.level;
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    const auto frame = r.render(fs);
    ASSERT_EQ(frame.level, c.level);
    if (scene == "sparse") {
        const auto& targets = r.pool().pool().targets();
        const auto invisible = std::count(targets.begin(), targets.end(), streaming::BrickPool::kInvisible);
        std::printf("[ figures ] sparse: %lld of %zu level-0 bricks invisible (skipped)\n", (long long)invisible,
                    targets.size());
        ASSERT_GT(invisible, int64_t(targets.size()) / 4) << "the scene must exercise empty-space skipping";
    }

    const reference::DenseLevels dense(*store);
    const auto matchedRef = reference::render(dense, reference::sceneOf(tf, fs, c.level, Integration::Segments));
    const auto convergedRef = reference::render(dense, reference::sceneOf(tf, fs, c.level, Integration::Converged));
    const auto matched = reference::compare(frame.rgba, matchedRef);
    const auto converged = reference::compare(frame.rgba, convergedRef);
    std::printf("[ figures ] | %s | %s | %g,%g,%g | %u | matched %s | converged %s |\n", c.technique, c.scene,
                store->info().spacing[0], store->info().spacing[1], store->info().spacing[2], c.level,
                matched.describe().c_str(), converged.describe().c_str());
    if (voxelGradient) {
        // The distance to the model it stands in for: phong with the gradient at every sample.
        auto unchanged = reference::sceneOf(tf, fs, c.level, Integration::Converged);
        unchanged.voxelGradient = false;
        const auto e = reference::compare(frame.rgba, reference::render(dense, unchanged));
        std::printf("[ figures ] | %s | %s | %u | against phong's integral with the gradient at every sample %s |\n",
                    c.technique, c.scene, c.level, e.describe().c_str());
    }
    EXPECT_TRUE(matched.finite);
    EXPECT_LE(matched.worstRelativeRmse(), kMatchedTolerance) << matched.describe();
    EXPECT_LE(converged.worstRelativeRmse(), c.convergedTolerance) << converged.describe();
    if (!(matched.worstRelativeRmse() <= kMatchedTolerance))
        ADD_FAILURE() << writeFailureImages(testName() + "-matched", fs.width, fs.height, frame.rgba, matchedRef);
    if (!(converged.worstRelativeRmse() <= c.convergedTolerance))
        ADD_FAILURE() << writeFailureImages(testName() + "-converged", fs.width, fs.height, frame.rgba, convergedRef);
}

INSTANTIATE_TEST_SUITE_P(Table, ReferenceAgreement,
                         // Converged tolerances: the measured worst channel (docs/rendering.md) + 25 %.
                         ::testing::Values(Case{"phantom", "ea", 0, 0.0032}, Case{"phantom", "phong", 0, 0.038},
                                           Case{"phantom", "ea", 1, 0.0028}, Case{"phantom", "phong", 1, 0.018},
                                           Case{"lobb-aniso", "ea", 0, 0.0056}, Case{"lobb-aniso", "phong", 0, 0.029},
                                           Case{"lobb-aniso", "ea", 1, 0.0042}, Case{"lobb-aniso", "phong", 1, 0.014},
                                           Case{"lobb-aniso-ortho", "phong", 0, 0.036},
                                           Case{"lobb-rotated", "ea", 0, 0.0054}, Case{"lobb-rotated", "phong", 0, 0.025},
                                           Case{"lobb-rotated", "phong", 1, 0.014}, Case{"lobb-flipped", "ea", 0, 0.0065},
                                           Case{"lobb-flipped", "phong", 0, 0.050}, Case{"sparse", "ea", 0, 0.0025},
                                           Case{"sparse", "phong", 0, 0.046}, Case{"phantom", "phong-voxel", 0, 0.037},
                                           Case{"phantom", "phong-voxel", 1, 0.019}, Case{"lobb-aniso", "phong-voxel", 0, 0.023},
                                           Case{"lobb-rotated", "phong-voxel", 0, 0.018},
                                           Case{"lobb-flipped", "phong-voxel", 0, 0.047},
                                           Case{"sparse", "phong-voxel", 0, 0.044}),
                         caseName);

// The renderer's distance to the integral is discretisation: a quarter of
// the step cuts it by more than half (jittered segments converge at first
// order in the step), on the scene and technique where it is largest.
// With the gradient from the voxels (--phong-gradient voxel) the same holds
// for the integral of its own model; its distance to the unchanged model's
// integral (the gradient at every sample) is reported beside it.
TEST_F(ReferenceAgreement, SmallerStepsTendToTheIntegral) {
    auto store = storeFor("lobb-aniso");
    auto tf = render::TransferFunction::preset("ct-bone", store->info().valueRange);
    render::FrameSettings fs;
    fs.technique = &illumination::phongTechnique();
    fs.width = 64;
    fs.height = 56;
    auto g = render::geometryOf(store->info());
    fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    const reference::DenseLevels dense(*store);
    const auto integral = reference::render(dense, reference::sceneOf(tf, fs, 0, Integration::Converged));
    for (bool voxel : {false, true}) {
        fs.params.phong.voxelGradient = voxel;
        const auto own = voxel ? reference::render(dense, reference::sceneOf(tf, fs, 0, Integration::Converged)) : integral;
        double previous = 1e300;
        for (double step : {0.5, 0.125}) {
            fs.stepVoxels = step;
            const auto frame = r.render(fs);
            const auto e = reference::compare(frame.rgba, own);
            std::printf("[ figures ] phong%s on lobb-aniso at step %g: against the integral %s\n", voxel ? " (voxel gradients)" : "",
                        step, e.describe().c_str());
            if (voxel)
                std::printf("[ figures ] phong (voxel gradients) on lobb-aniso at step %g: against the sample-gradient "
                            "integral %s\n",
                            step, reference::compare(frame.rgba, integral).describe().c_str());
            EXPECT_LT(e.worstRelativeRmse(), previous / 2);
            previous = e.worstRelativeRmse();
        }
    }
}

}  // namespace
}  // namespace svi::test
