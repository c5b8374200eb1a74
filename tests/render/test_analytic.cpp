// The renderer against closed-form answers: a homogeneous box under oblique
// perspective rays, each pixel with its own path length computed here, and
// the camera's projection of known points. Nothing here calls the renderer's
// camera or geometry code; expected values come from docs/rendering.md.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <glm/glm.hpp>
#include <numbers>

#include "gpu_fixture.h"
#include "render/renderer.h"
#include "sparse/slab_source.h"

namespace svi::test {
namespace {

// The camera of docs/rendering.md ("Camera"), written out again.
struct PinholeCamera {
    glm::dvec3 eye, f, right, up;
    double halfH, aspect;
    PinholeCamera(const render::Camera& c, uint32_t W, uint32_t H)
        : eye(c.eye), f(glm::normalize(c.target - c.eye)), halfH(std::tan(c.vfovDegrees * std::numbers::pi / 360)),
          aspect(double(W) / H) {
        right = glm::normalize(glm::cross(f, c.up));
        up = glm::cross(right, f);
    }
    glm::dvec3 dir(uint32_t W, uint32_t H, uint32_t i, uint32_t j) const {
        const double sx = 2 * (i + 0.5) / W - 1, sy = 1 - 2 * (j + 0.5) / H;
        return glm::normalize(f + sx * halfH * aspect * right + sy * halfH * up);
    }
    /// Continuous pixel coordinates (i + 0.5 at a pixel centre) of world point p.
    glm::dvec2 project(const glm::dvec3& p, uint32_t W, uint32_t H) const {
        const glm::dvec3 v = p - eye;
        const double z = glm::dot(v, f);
        const double sx = glm::dot(v, right) / (z * halfH * aspect), sy = glm::dot(v, up) / (z * halfH);
        return {(sx + 1) / 2 * W, (1 - sy) / 2 * H};
    }
};

// Length of the ray o + t d (d unit, t >= 0) inside the axis-aligned box [lo, hi].
double chord(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& lo, const glm::dvec3& hi) {
    double t0 = 0, t1 = 1e300;
    for (int a = 0; a < 3; ++a) {
        const double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
        t0 = std::max(t0, std::min(ta, tb));
        t1 = std::min(t1, std::max(ta, tb));
    }
    return std::max(0.0, t1 - t0);
}

class Analytic : public GpuTest {
protected:
    std::unique_ptr<sparse::Store> volume(const std::string& name, sparse::VolumeInfo vi, const std::vector<float>& v) {
        vi.type = sparse::ValueType::F32;
        vi.sourceFormat = "generated";
        auto src = sparse::memorySource(vi, std::as_bytes(std::span(v)));
        sparse::WriteOptions wo;
        wo.brickSize = 16;
        sparse::writeStore(*src, scratch_.file(name), wo);
        return sparse::Store::open(scratch_.file(name));
    }
};

// A homogeneous box (anisotropic spacing, origin away from 0) seen by an
// oblique perspective camera that also sees around it. Every pixel: T =
// exp(−σt L) with L its own chord through the box, C = c (1 − T) on each
// channel; pixels that miss are exactly 0. The step (0.37 Δref) divides no
// chord, so each ray's last segment is short.
TEST_F(Analytic, HomogeneousBoxUnderObliqueRays) {
    sparse::VolumeInfo vi;
    vi.dims = {20, 18, 13};
    vi.spacing = {1.25, 1, 1.5};
    vi.origin = {-7, 4, 30};
    auto store = volume("box.vdb", vi, std::vector<float>(20 * 18 * 13, 1.0f));
    const glm::dvec3 lo = glm::dvec3(-7, 4, 30) - 0.5 * glm::dvec3(1.25, 1, 1.5);
    const glm::dvec3 hi = lo + glm::dvec3(20 * 1.25, 18, 13 * 1.5);
    const double alpha = 0.03;
    const glm::dvec3 colour(0.2, 0.5, 0.8);
    render::TransferFunction tf({{0, {colour, alpha}}, {2, {colour, alpha}}});
    render::FrameSettings fs;
    fs.width = 96;
    fs.height = 64;
    fs.stepVoxels = 0.37;
    fs.terminateBelow = 0;
    fs.camera.eye = 0.5 * (lo + hi) + glm::dvec3(24, 18, 40);
    fs.camera.target = 0.5 * (lo + hi) + glm::dvec3(-2, 1, 0);
    fs.camera.vfovDegrees = 45;
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    const auto img = r.render(fs);
    const PinholeCamera cam(fs.camera, fs.width, fs.height);
    const double sigma = -std::log(1 - alpha) / 1.0;  // Δref = the smallest spacing, 1
    double worst = 0;
    size_t covered = 0, missed = 0;
    for (uint32_t j = 0; j < fs.height; ++j)
        for (uint32_t i = 0; i < fs.width; ++i) {
            const double L = chord(fs.camera.eye, cam.dir(fs.width, fs.height, i, j), lo, hi);
            const float* px = &img.rgba[(size_t(j) * fs.width + i) * 4];
            if (L == 0) {
                ++missed;
                for (int c = 0; c < 4; ++c) ASSERT_EQ(px[c], 0.0f) << "pixel " << i << "," << j << " misses the box";
                continue;
            }
            ++covered;
            const double a = 1 - std::exp(-sigma * L);
            worst = std::max(worst, std::abs(px[3] - a));
            for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(px[c] - colour[c] * a));
        }
    std::printf("[ figures ] oblique box: %zu pixels covered, %zu missed, worst |error| over RGBA %.3g\n", covered,
                missed, worst);
    ASSERT_GT(covered, 1000u);
    ASSERT_GT(missed, 500u);
    // 32-bit floats along ~50 segments (measured 5.8e-7).
    EXPECT_LE(worst, 1e-5);
}

// Small opaque cubes at known world positions land on the pixels the camera
// formula gives: a mirror image, a wrong field of view or aspect moves them.
TEST_F(Analytic, CameraProjectsKnownPoints) {
    sparse::VolumeInfo vi;
    vi.dims = {32, 24, 20};
    vi.spacing = {1, 1, 1};
    vi.origin = {5, -2, 1};
    std::vector<float> v(32 * 24 * 20, 0.0f);
    // Cubes of 2^3 voxels, centred between voxels i0 and i0 + 1.
    const std::vector<glm::ivec3> corners = {{2, 3, 4}, {27, 4, 15}, {6, 19, 10}, {25, 18, 3}};
    for (const auto& c : corners)
        for (int z = 0; z < 2; ++z)
            for (int y = 0; y < 2; ++y)
                for (int x = 0; x < 2; ++x) v[(c.x + x) + 32 * ((c.y + y) + 24 * size_t(c.z + z))] = 1;
    auto store = volume("cubes.vdb", vi, v);
    render::TransferFunction tf({{0.45, {1, 1, 1, 0}}, {0.55, {1, 1, 1, 1}}});
    render::FrameSettings fs;
    fs.width = 160;
    fs.height = 100;  // not square: the aspect matters
    fs.camera.eye = {40, 30, 70};
    fs.camera.target = {21, 9, 11};
    fs.camera.up = {0.1, 1, 0};
    fs.camera.vfovDegrees = 35;
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    const auto img = r.render(fs);
    const PinholeCamera cam(fs.camera, fs.width, fs.height);
    double total = 0, found = 0;
    for (size_t p = 3; p < img.rgba.size(); p += 4) total += img.rgba[p];
    for (const auto& c : corners) {
        const glm::dvec3 world = glm::dvec3(5, -2, 1) + glm::dvec3(c) + 0.5;
        const glm::dvec2 want = cam.project(world, fs.width, fs.height);
        // Alpha-weighted centroid within 6 pixels of the expected position.
        double w = 0, sx = 0, sy = 0;
        for (int j = int(want.y) - 6; j <= int(want.y) + 6; ++j)
            for (int i = int(want.x) - 6; i <= int(want.x) + 6; ++i) {
                if (i < 0 || j < 0 || i >= int(fs.width) || j >= int(fs.height)) continue;
                const double a = img.rgba[(size_t(j) * fs.width + i) * 4 + 3];
                w += a;
                sx += a * (i + 0.5);
                sy += a * (j + 0.5);
            }
        ASSERT_GT(w, 0.5) << "nothing drawn near the expected pixel " << want.x << "," << want.y;
        found += w;
        const glm::dvec2 got(sx / w, sy / w);
        std::printf("[ figures ] cube at %g,%g,%g: expected pixel %.2f,%.2f, drawn at %.2f,%.2f\n", world.x, world.y,
                    world.z, want.x, want.y, got.x, got.y);
        EXPECT_LT(glm::length(got - want), 0.35);
    }
    // Everything drawn lies near an expected position: nothing mirrored elsewhere.
    EXPECT_GT(found, 0.99 * total);
}

}  // namespace
}  // namespace svi::test
