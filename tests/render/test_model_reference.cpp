// The reference checked on its own (CPU only): analytic cases it must meet
// exactly, and that its converged integrator is converged.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <glm/glm.hpp>

#include "reference/model_reference.h"
#include "sparse/scenes.h"
#include "sparse/slab_source.h"
#include "test_util.h"

namespace svi::test {
namespace {

using reference::Integration;

std::unique_ptr<sparse::Store> writeVolume(const ScratchDir& dir, const std::string& name, sparse::VolumeInfo vi,
                                           const std::vector<float>& voxels) {
    vi.type = sparse::ValueType::F32;
    vi.sourceFormat = "generated";
    auto src = sparse::memorySource(vi, std::as_bytes(std::span(voxels)));
    sparse::writeStore(*src, dir.file(name));
    return sparse::Store::open(dir.file(name));
}

// A homogeneous box seen along z, its depth no multiple of the step: both
// integrators give T = exp(−σt L) and C = c (1 − T) on every channel.
TEST(ModelReference, HomogeneousBoxIsExact) {
    ScratchDir dir;
    sparse::VolumeInfo vi;
    vi.dims = {6, 5, 13};
    vi.spacing = {1, 1, 1.5};
    vi.origin = {2, -3, 7};
    auto store = writeVolume(dir, "box.vdb", vi, std::vector<float>(6 * 5 * 13, 1.0f));
    const reference::DenseLevels dense(*store);
    reference::Scene s;
    s.tf = {{0, {0.2, 0.5, 0.8, 0.02}}, {2, {0.2, 0.5, 0.8, 0.02}}};
    s.orthographic = true;
    s.eye = {4.5, -1, 100};
    s.target = {4.5, -1, 0};
    s.orthoHeight = 3;
    s.width = s.height = 4;
    s.stepDeltaRef = 0.37;  // 19.5 / 0.37 = 52.7 segments: the last one is short
    const double T = std::exp(std::log(1 - 0.02) * 13 * 1.5);
    for (auto integration : {Integration::Segments, Integration::Converged}) {
        s.integration = integration;
        const auto img = reference::render(dense, s);
        for (size_t p = 0; p < img.size(); p += 4) {
            EXPECT_NEAR(img[p + 3], 1 - T, 1e-12);
            EXPECT_NEAR(img[p + 0], 0.2 * (1 - T), 1e-12);
            EXPECT_NEAR(img[p + 1], 0.5 * (1 - T), 1e-12);
            EXPECT_NEAR(img[p + 2], 0.8 * (1 - T), 1e-12);
        }
    }
}

// Converged means converged: four times the substeps change the image by
// less than 3e-4 relative on a lit scene with sharp opacity edges (measured
// 1.4e-4 in colour, 7e-7 in alpha), two orders below the renderer's
// discretisation error it measures. Colour converges more slowly than alpha
// (about h^1.5): the normal jumps where the transfer function has a kink.
TEST(ModelReference, SubstepsConverge) {
    ScratchDir dir;
    auto src = sparse::makeScene("phantom", 32);
    sparse::writeStore(*src, dir.file("phantom.vdb"));
    auto store = sparse::Store::open(dir.file("phantom.vdb"));
    const reference::DenseLevels dense(*store);
    reference::Scene s;
    const double hi = store->info().valueRange[1];
    s.tf = {{0.3 * hi, {0.9, 0.7, 0.6, 0}}, {0.5 * hi, {1, 0.9, 0.8, 0.4}}, {hi, {1, 1, 1, 0.9}}};
    s.shading = reference::Shading::BlinnPhong;
    s.eye = {60, 50, 90};
    s.target = {16, 16, 16};
    s.width = s.height = 32;
    const auto base = reference::render(dense, s);
    s.substepsPerDeltaRef *= 4;
    const auto fine = reference::render(dense, s);
    const auto e = reference::compare(std::vector<float>(base.begin(), base.end()), fine);
    std::printf("[ figures ] reference at %u vs %u substeps per delta_ref: %s\n", s.substepsPerDeltaRef / 4,
                s.substepsPerDeltaRef, e.describe().c_str());
    EXPECT_LT(e.worstRelativeRmse(), 3e-4);
}

// The matched integrator tends to the converged one as the step shrinks.
TEST(ModelReference, SegmentsTendToTheIntegral) {
    ScratchDir dir;
    auto src = sparse::makeScene("marschner-lobb", 24);
    sparse::writeStore(*src, dir.file("lobb.vdb"));
    auto store = sparse::Store::open(dir.file("lobb.vdb"));
    const reference::DenseLevels dense(*store);
    reference::Scene s;
    const double hi = store->info().valueRange[1];
    s.tf = {{0.4 * hi, {0.5, 0.8, 1, 0}}, {0.6 * hi, {1, 0.6, 0.3, 0.6}}};
    s.eye = {40, 30, 60};
    s.target = {12, 12, 12};
    s.width = s.height = 24;
    const auto integral = reference::render(dense, s);
    s.integration = Integration::Segments;
    double previous = 1e300;
    for (double step : {1.0, 0.25, 1.0 / 16}) {
        s.stepDeltaRef = step;
        const auto img = reference::render(dense, s);
        const double e = reference::compare(std::vector<float>(img.begin(), img.end()), integral).worstRelativeRmse();
        std::printf("[ figures ] segments of %.4g delta_ref against the integral: %.3g\n", step, e);
        EXPECT_LT(e, previous / 2);
        previous = e;
    }
}

}  // namespace
}  // namespace svi::test
