// Stability: the scenes where volume-illumination methods are known to fail
// (docs/testing.md, "Stability"). Where a method should hold, a test asserts
// a bound against the independent reference (tests/reference/); where it is
// known to fail, it measures the failure and asserts that it stays what the
// docs say, so that a change for better or worse shows.
//
// With SVI_STABILITY_IMAGES=DIR every case also renders each technique at
// its defaults into DIR/<case>-<technique>.png (a technique that refuses the
// case gets a dark red tile); bench/stability-sheet.sh tiles them.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <glm/glm.hpp>
#include <random>

#include "cache_voxels.h"
#include "gpu_fixture.h"
#include "reference/model_reference.h"
#include "render/image_compare.h"
#include "render/image_io.h"
#include "render/renderer.h"
#include "sparse/errors.h"
#include "sparse/slab_source.h"

namespace svi::test {
namespace {

using reference::Integration;

constexpr const char* kTechniques[] = {"ea", "phong", "lao", "pwi", "sh", "path"};

bool finite(const std::vector<float>& v) {
    for (float x : v)
        if (!std::isfinite(x)) return false;
    return true;
}

class Stability : public GpuTest {
protected:
    render::FrameSettings frame(const sparse::Store& store, const std::string& technique, uint32_t w = 40,
                                uint32_t h = 40, const glm::dvec3& view = render::kDefaultViewDirection) {
        render::FrameSettings fs;
        fs.technique = &illumination::findTechnique(technique);
        fs.width = w;
        fs.height = h;
        const auto g = render::geometryOf(store.info());
        fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective, view);
        fs.params.path.spp = 64;
        fs.params.path.bounces = 1;
        fs.params.keepCacheValues = true;
        return fs;
    }

    // A store of f32 voxels (x fastest) with the given spacing.
    std::unique_ptr<sparse::Store> volume(const std::string& name, sparse::Dims dims, const std::vector<float>& v,
                                          sparse::Vec3d spacing = {1, 1, 1}, uint32_t brickSize = 16) {
        sparse::VolumeInfo vi;
        vi.dims = dims;
        vi.type = sparse::ValueType::F32;
        vi.spacing = spacing;
        vi.sourceFormat = "generated";
        auto src = sparse::memorySource(vi, std::as_bytes(std::span(v)));
        sparse::WriteOptions wo;
        wo.brickSize = brickSize;
        const std::string path = scratch_.file(name + ".vdb");
        sparse::writeStore(*src, path, wo);
        return sparse::Store::open(path);
    }

    // A generated scene's voxels as floats.
    static std::vector<float> sceneVoxels(const std::string& scene, uint64_t n) {
        auto src = sparse::makeScene(scene, n);
        const auto& vi = src->info();
        std::vector<std::byte> raw(sparse::voxelCount(vi.dims) * sparse::bytesOf(vi.type));
        src->readSlices(vi.dims[2], raw);
        std::vector<float> v(sparse::voxelCount(vi.dims));
        for (size_t i = 0; i < v.size(); ++i)
            v[i] = vi.type == sparse::ValueType::U8 ? float(uint8_t(raw[i])) : reinterpret_cast<const float*>(raw.data())[i];
        return v;
    }

    // The renderer against the reference's discretisation of the same frame.
    static double matchedError(const sparse::Store& store, const render::TransferFunction& tf,
                               const render::FrameSettings& fs, const render::FrameResult& img) {
        const reference::DenseLevels dense(store);
        const auto ref = reference::render(dense, reference::sceneOf(tf, fs, 0, Integration::Segments));
        return reference::compare(img.rgba, ref).worstRelativeRmse();
    }

    // The sheet's row for this case: every technique at its defaults.
    void sheetRow(const std::string& caseName, const sparse::Store& store, const render::TransferFunction& tf,
                  render::FrameSettings fs, const streaming::PoolOptions& po = {}) {
        const char* dir = std::getenv("SVI_STABILITY_IMAGES");
        if (!dir || !*dir) return;
        std::filesystem::create_directories(dir);
        fs.width = fs.height = 128;
        render::Renderer r(ctx());
        r.setVolume(store, tf, po);
        for (const char* t : kTechniques) {
            fs.technique = &illumination::findTechnique(t);
            std::vector<float> rgba;
            try {
                rgba = r.render(fs).rgba;
            } catch (const InputError& e) {
                std::printf("[ sheet ] %s, %s: refused: %s\n", caseName.c_str(), t, e.what());
                rgba.assign(size_t(fs.width) * fs.height * 4, 0.0f);
                for (size_t i = 0; i < rgba.size(); i += 4) rgba[i] = 0.25f, rgba[i + 3] = 1;
            }
            render::writePng(std::string(dir) + "/" + caseName + "-" + t + ".png", fs.width, fs.height, rgba, fs.background);
        }
    }
};

// Thin occluders. A one-voxel plate (opacity 0.95) above a faint slab, the
// light straight down:
// - pwi's chained segments carry the plate's shadow to the slab 11 voxels
//   below (bound);
// - local AO cannot: the plate lies beyond R, so A under it is what it is
//   without the plate, while the true transmittance to the light is small
//   (the known failure, measured);
// - level 1 averages the plate with its empty neighbours: its shadow lets
//   through far more light (the known failure of brick-level LOD, measured
//   on the data by the reference, and followed by pwi).
TEST_F(Stability, ThinWallShadowsAndLeaks) {
    const uint64_t n = 32;
    std::vector<float> withPlate(n * n * n, 0.0f), withoutPlate;
    auto at = [&](uint64_t x, uint64_t y, uint64_t z) -> float& { return withPlate[x + n * (y + n * z)]; };
    for (uint64_t z = 2; z < 30; ++z)
        for (uint64_t x = 2; x < 30; ++x) {
            for (uint64_t y = 6; y < 10; ++y) at(x, y, z) = 0.4f;  // the receiving slab
        }
    withoutPlate = withPlate;
    for (uint64_t z = 2; z < 30; ++z)
        for (uint64_t x = 2; x < 30; ++x) at(x, 20, z) = 1.0f;  // the plate
    auto plate = volume("plate", {n, n, n}, withPlate), open = volume("open", {n, n, n}, withoutPlate);
    render::TransferFunction tf({{0, {1, 1, 1, 0}}, {0.4, {0.9, 0.9, 0.9, 0.1}}, {1, {1, 1, 1, 0.95}}});
    const auto points = reference::controlPoints(tf);
    const glm::dvec3 toLight(0, 1, 0);
    const reference::DenseLevels dense(*plate);

    // Mean of `value` over the slab's voxels away from the plate's edges.
    auto overSlab = [&](render::Renderer& r, const illumination::Technique& t, uint32_t spacing, auto&& value) {
        double sum = 0, truth0 = 0, truth1 = 0;
        int count = 0;
        forEachCacheTexel(r, t, dense.info(), spacing, 1, 1,
                          [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t, const float* v) {
                              if (p.y < 6 || p.y > 9 || p.x < 10 || p.x > 22 || p.z < 10 || p.z > 22) return;
                              sum += value(p, v);
                              truth0 += reference::transmittanceToLight(dense, points, 0, p, toLight, 0.125);
                              truth1 += reference::transmittanceToLight(dense, points, 1, p, toLight, 0.125);
                              ++count;
                          });
        EXPECT_GT(count, 0);
        return std::array<double, 3>{sum / count, truth0 / count, truth1 / count};
    };
    auto cacheValue = [](const glm::dvec3&, const float* v) { return double(v[0]); };

    render::Renderer r(ctx());
    r.setVolume(*plate, tf);
    auto fs = frame(*plate, "pwi");
    fs.lights = {illumination::parseLight("dir:0,-1,0")};
    r.render(fs);
    const auto pwi = overSlab(r, illumination::pwiTechnique(), 1, cacheValue);

    fs.technique = &illumination::laoTechnique();
    r.render(fs);
    const auto lao = overSlab(r, illumination::laoTechnique(), 1, cacheValue);
    render::Renderer ro(ctx());
    ro.setVolume(*open, tf);
    ro.render(fs);
    double laoOpen = 0;
    int openCount = 0;
    forEachCacheTexel(ro, illumination::laoTechnique(), dense.info(), 1, 1, 1,
                      [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t, const float* v) {
                          if (p.y < 6 || p.y > 9 || p.x < 10 || p.x > 22 || p.z < 10 || p.z > 22) return;
                          laoOpen += v[0];
                          ++openCount;
                      });
    laoOpen /= openCount;

    render::Renderer r1(ctx());
    streaming::PoolOptions po1;
    po1.level = 1;
    r1.setVolume(*plate, tf, po1);
    fs.technique = &illumination::pwiTechnique();
    r1.render(fs);
    const auto pwi1 = overSlab(r1, illumination::pwiTechnique(), 1, cacheValue);

    std::printf("[ figures ] thin wall, slab under the plate: true transmittance to the light %.4f (level 1: %.4f); "
                "pwi %.4f (level 1: %.4f); lao A %.4f with the plate, %.4f without\n",
                pwi[1], pwi[2], pwi[0], pwi1[0], lao[0], laoOpen);
    EXPECT_NEAR(pwi[0], pwi[1], 0.03) << "pwi carries the plate's shadow";
    EXPECT_LT(pwi[1], 0.3) << "the plate casts a deep shadow";
    EXPECT_NEAR(lao[0], laoOpen, 1e-3) << "lao does not see the plate beyond R (the documented failure)";
    EXPECT_GT(pwi[2], pwi[1] + 0.15) << "level 1 lets more light through the plate (the documented failure)";
    EXPECT_NEAR(pwi1[0], pwi1[2], 0.05) << "pwi at level 1 follows level 1's data";
    sheetRow("thin-wall", *plate, tf, frame(*plate, "ea", 40, 40, {0.35, 0.5, 1}));
}

// Noise (low SNR): the phantom with Gaussian noise of sigma 20 (of 250).
// Gradient shading differentiates the noise into speckle; AO and pwi
// integrate over many voxels and average it out. Measured as each
// technique's distance between the noisy and the clean image.
TEST_F(Stability, NoiseSpecklesGradientsMoreThanIntegrals) {
    const uint64_t n = 32;
    const auto clean = sceneVoxels("phantom", n);
    auto noisy = clean;
    std::mt19937 rng(12345);
    std::normal_distribution<float> noise(0.0f, 20.0f);
    for (float& v : noisy) v = std::clamp(v + noise(rng), 0.0f, 255.0f);
    auto cs = volume("clean", {n, n, n}, clean), ns = volume("noisy", {n, n, n}, noisy);
    const auto tf = render::TransferFunction::preset("ct-soft", {0, 255});
    render::Renderer rc(ctx()), rn(ctx());
    rc.setVolume(*cs, tf);
    rn.setVolume(*ns, tf);
    std::map<std::string, double> d;
    for (const char* t : {"phong", "lao", "pwi"}) {
        const auto fs = frame(*cs, t, 48, 48);
        const auto a = rc.render(fs), b = rn.render(fs);
        ASSERT_TRUE(finite(b.rgba));
        d[t] = render::relativeRmse(b.rgba, a.rgba);
        std::printf("[ figures ] noise sigma 20: %s noisy against clean, relative RMSE %.4f, SSIM %.4f\n", t, d[t],
                    render::ssim(b.rgba, a.rgba, 48, 48));
    }
    EXPECT_GT(d["phong"], 1.5 * d["lao"]) << "gradient speckle exceeds AO's noise";
    EXPECT_GT(d["phong"], 1.5 * d["pwi"]) << "gradient speckle exceeds pwi's noise";
    EXPECT_LT(d["lao"], 0.15);
    EXPECT_LT(d["pwi"], 0.15);
    sheetRow("noise", *ns, tf, frame(*ns, "ea"));
}

// A point light at the centre of the volume: phong shades from it (matched
// to the reference, which attenuates nothing and skips a light at the
// sample); sh evaluates the visibility towards it per sample and stays
// finite and non-negative; path, finite and non-negative too; pwi chains
// its segments to the light and matches the reference image shaded with
// shadow rays to it (Pwi.PointLightChainsApproachTheShadowRays has the
// cache's figures).
TEST_F(Stability, PointLightInsideTheVolume) {
    auto store = sceneStore("phantom", 32, 16);
    const auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, "phong");
    fs.lights = {illumination::parseLight("point:15.5,15.5,15.5")};
    const auto img = r.render(fs);
    const double e = matchedError(*store, tf, fs, img);
    std::printf("[ figures ] point light inside: phong against the reference, worst channel %.2e\n", e);
    EXPECT_LT(e, 1e-3);
    fs.technique = &illumination::shTechnique();
    fs.params.environment = nullptr;
    const auto sh = r.render(fs);
    ASSERT_TRUE(finite(sh.rgba));
    for (float c : sh.rgba) EXPECT_GE(c, 0.0f);
    // path takes it as it takes any light (its agreement with the
    // reference under a light inside: Path.MapAndPointLightConverge...).
    fs.technique = &illumination::pathTechnique();
    fs.params.path.spp = 16;
    const auto path = r.render(fs);
    ASSERT_TRUE(finite(path.rgba));
    for (float c : path.rgba) EXPECT_GE(c, 0.0f);
    fs.technique = &illumination::pwiTechnique();
    const auto pwi = r.render(fs);
    ASSERT_TRUE(finite(pwi.rgba));
    for (float c : pwi.rgba) EXPECT_GE(c, 0.0f);
    const double ep = matchedError(*store, tf, fs, pwi);
    std::printf("[ figures ] point light inside: pwi against the reference, worst channel %.2e\n", ep);
    EXPECT_LT(ep, 0.01);  // measured 7.9e-3
    sheetRow("light-inside", *store, tf, fs);
}

// A narrow spike in the transfer function (opacity 0.8 over 4 % of the value
// range) on the Marschner-Lobb signal: the samples alias against the spike
// until the step resolves it. The error against the converged integral falls
// with the step, and is large at a step of one voxel.
TEST_F(Stability, NarrowTransferFunctionSpikeAliasesWithTheStep) {
    auto store = sceneStore("marschner-lobb", 32, 16);
    const auto range = store->info().valueRange;
    const double mid = 0.5 * (range[0] + range[1]), w = 0.02 * (range[1] - range[0]);
    render::TransferFunction tf({{range[0], {1, 1, 1, 0}}, {mid - w, {1, 0.8, 0.5, 0}}, {mid, {1, 0.8, 0.5, 0.8}},
                                 {mid + w, {1, 0.8, 0.5, 0}}, {range[1], {1, 1, 1, 0}}});
    const reference::DenseLevels dense(*store);
    auto fs = frame(*store, "ea");
    const auto converged = reference::render(dense, reference::sceneOf(tf, fs, 0, Integration::Converged));
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    std::map<double, double> e;
    for (double step : {2.0, 1.0, 0.5, 0.25, 0.125}) {
        fs.stepVoxels = step;
        e[step] = reference::compare(r.render(fs).rgba, converged).worstRelativeRmse();
        std::printf("[ figures ] spike transfer function, ea at step %g: worst channel %.4f against the integral\n", step,
                    e[step]);
    }
    EXPECT_LT(e[0.5], e[1.0]);
    EXPECT_LT(e[0.25], e[0.5]);
    EXPECT_LT(e[0.125], e[0.25]);
    EXPECT_GT(e[1.0], 3 * e[0.125]) << "aliasing at one voxel per step";
    EXPECT_LT(e[0.125], 0.05);
    sheetRow("spike-tf", *store, tf, frame(*store, "ea"));
}

// Strongly anisotropic voxels (1 x 1 x 8): Δref is the smallest spacing, so
// a step of 0.5 takes 16 samples per slice along z; gradients and caches map
// through A^-T and A^-1. Each technique without noise matches the reference.
TEST_F(Stability, StronglyAnisotropicSpacing) {
    const uint64_t n = 32;
    auto store = volume("aniso", {n, n, n}, sceneVoxels("phantom", n), {1, 1, 8});
    const auto tf = render::TransferFunction::preset("ct-soft", {0, 255});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    for (const char* t : {"ea", "phong", "lao"}) {
        const auto fs = frame(*store, t);
        const auto img = r.render(fs);
        const double e = matchedError(*store, tf, fs, img);
        std::printf("[ figures ] spacing 1 x 1 x 8: %s against the reference, worst channel %.2e\n", t, e);
        EXPECT_LT(e, 1e-3) << t;
    }
    sheetRow("anisotropic", *store, tf, frame(*store, "ea"));
}

// The steps at the ends of --step's range. One segment per ray (step 10^6)
// and 64 per voxel (1/64) both match the reference's segments. A ray of
// 70 400 samples (a 1100-voxel rod at step 1/64) runs past lavapipe's loop
// limit (65 535 iterations of an invocation's loops in all, which cut such
// rays short before): the ray caster pauses it and goes on in further passes
// (shaders/raycast.glsl, RayStateBlock), so the rod's opacity is the
// integral's on every device, with phong's sample loop too.
TEST_F(Stability, ExtremeStepsAndTheLoopLimit) {
    auto store = sceneStore("phantom", 32, 16);
    const auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    for (double step : {1e6, 1.0 / 64}) {
        auto fs = frame(*store, "ea", 24, 24);
        fs.stepVoxels = step;
        const auto img = r.render(fs);
        ASSERT_TRUE(finite(img.rgba));
        const double e = matchedError(*store, tf, fs, img);
        std::printf("[ figures ] step %g: ea against the reference, worst channel %.2e\n", step, e);
        EXPECT_LT(e, 1e-3) << "step " << step;
    }

    const uint64_t len = 1100;
    auto rod = volume("rod", {len, 4, 4}, std::vector<float>(len * 16, 1.0f));
    render::TransferFunction thin({{0, {1, 1, 1, 0.001}}, {2, {1, 1, 1, 0.001}}});
    render::Renderer rr(ctx());
    rr.setVolume(*rod, thin);
    render::FrameSettings fs;
    fs.technique = &illumination::eaTechnique();
    fs.width = fs.height = 2;
    fs.camera.projection = render::Projection::Orthographic;
    fs.camera.eye = {-100, 1.5, 1.5};
    fs.camera.target = {0, 1.5, 1.5};
    fs.camera.orthoHeight = 1;
    fs.stepVoxels = 1.0 / 64;
    const double full = 1 - std::pow(1 - 0.001, double(len));
    const bool lavapipe = ctx().deviceDescription().find("llvmpipe") != std::string::npos;
    for (const auto* t : {&illumination::eaTechnique(), &illumination::phongTechnique()}) {
        fs.technique = t;
        const auto img = rr.render(fs);
        double alpha = 0;
        for (size_t p = 0; p < 4; ++p) alpha += img.rgba[4 * p + 3] / 4;
        std::printf("[ figures ] %s, a ray of %llu voxels at step 1/64 (%llu samples): alpha %.4f, the integral %.4f, "
                    "%u passes (%s)\n",
                    std::string(t->name()).c_str(), (unsigned long long)len, (unsigned long long)(len * 64), alpha, full,
                    img.passes, lavapipe ? "lavapipe" : "GPU");
        EXPECT_NEAR(alpha, full, 1e-3) << t->name();
        if (lavapipe) {
            EXPECT_GT(img.passes, 1u) << "the ray paused at the loop limit";
        }
    }
    auto sheetFs = frame(*store, "ea");
    sheetFs.stepVoxels = 1.0 / 64;
    sheetRow("step-1-64", *store, tf, sheetFs);
}

// An empty transfer function leaves every technique's image exactly empty;
// a fully opaque one gives finite images, alpha 1 wherever a ray enters the
// box, and caches within [0, 1].
TEST_F(Stability, EmptyAndOpaqueTransferFunctions) {
    auto store = sceneStore("phantom", 32, 16);
    render::TransferFunction empty({{0, {1, 1, 1, 0}}, {255, {1, 1, 1, 0}}});
    render::TransferFunction opaque({{0, {0.8, 0.8, 0.8, 1}}, {255, {0.8, 0.8, 0.8, 1}}});
    for (const char* t : kTechniques) {
        render::Renderer r(ctx());
        r.setVolume(*store, empty);
        const auto img = r.render(frame(*store, t, 16, 16));
        for (float c : img.rgba) ASSERT_EQ(c, 0.0f) << t << " with an empty transfer function";
    }
    render::Renderer r(ctx());
    r.setVolume(*store, opaque);
    for (const char* t : kTechniques) {
        const auto fs = frame(*store, t, 16, 16);
        const auto img = r.render(fs);
        ASSERT_TRUE(finite(img.rgba)) << t;
        // The centre pixel's ray crosses the whole box.
        const size_t c = 4 * (8 * 16 + 8);
        EXPECT_GT(img.rgba[c + 3], 0.999) << t;
        for (size_t i = 3; i < img.rgba.size(); i += 4) EXPECT_LE(img.rgba[i], 1.0f) << t;
        // (phong renders with its gradient at the sample here: its cache is empty.)
        if (const auto* cache = r.cache(*fs.technique); cache && cache->bricks() > 0 && std::string(t) != "sh" && std::string(t) != "path")
            forEachCacheTexel(r, *fs.technique, store->info(), 1, 1, 7,
                              [&](const glm::dvec3&, const std::array<int64_t, 3>&, uint32_t, const float* v) {
                                  EXPECT_GE(v[0], 0.0f) << t;
                                  EXPECT_LE(v[0], 1.0f) << t;
                              });
    }
    sheetRow("opaque-tf", *store, opaque, frame(*store, "ea"));
}

// A volume of one voxel: every technique renders it; ea's image matches the
// reference (a cube of one voxel, sampled with clamp-to-edge).
TEST_F(Stability, SingleVoxelVolume) {
    auto store = volume("one", {1, 1, 1}, {1.0f});
    render::TransferFunction tf({{0, {1, 1, 1, 0}}, {1, {1, 0.6, 0.3, 0.5}}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    for (const char* t : kTechniques) {
        const auto fs = frame(*store, t, 16, 16);
        const auto img = r.render(fs);
        ASSERT_TRUE(finite(img.rgba)) << t;
        EXPECT_GT(img.rgba[4 * (8 * 16 + 8) + 3], 0.3) << t << ": the voxel is seen";
        if (std::string(t) == "ea") {
            const double e = matchedError(*store, tf, fs, img);
            std::printf("[ figures ] one voxel: ea against the reference, worst channel %.2e\n", e);
            EXPECT_LT(e, 1e-3);
        }
    }
    sheetRow("one-voxel", *store, tf, frame(*store, "ea"));
}

// The eye inside the volume, looking along +z from its centre: rays start
// at the eye, not at the box's near face.
TEST_F(Stability, CameraInsideTheVolume) {
    auto store = sceneStore("phantom", 32, 16);
    const auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, "ea");
    fs.camera.eye = {15.5, 15.5, 15.5};
    fs.camera.target = {15.5, 15.5, 40};
    fs.camera.vfovDegrees = 60;
    for (const char* t : kTechniques) {
        fs.technique = &illumination::findTechnique(t);
        const auto img = r.render(fs);
        ASSERT_TRUE(finite(img.rgba)) << t;
        if (std::string(t) == "ea" || std::string(t) == "phong") {
            const double e = matchedError(*store, tf, fs, img);
            std::printf("[ figures ] camera inside: %s against the reference, worst channel %.2e\n", t, e);
            EXPECT_LT(e, 1e-3) << t;
        }
    }
    sheetRow("camera-inside", *store, tf, fs);
}

// Extreme data values: float voxels spanning ±3e38, and a range of 1e-30.
// The store's statistics, the atlas's encoding and the transfer function's
// table all work in the data's own range.
TEST_F(Stability, ExtremeDataValues) {
    const uint64_t n = 24;
    const auto base = sceneVoxels("phantom", n);
    for (auto [name, scale, offset] : {std::tuple{"huge", 2.3e36, -2.9e38}, std::tuple{"tiny", 4e-33, 1e-30}}) {
        std::vector<float> v(base.size());
        for (size_t i = 0; i < v.size(); ++i) v[i] = float(offset + scale * base[i]);
        auto store = volume(name, {n, n, n}, v);
        const auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
        render::Renderer r(ctx());
        r.setVolume(*store, tf);
        const auto fs = frame(*store, "ea", 24, 24);
        const auto img = r.render(fs);
        ASSERT_TRUE(finite(img.rgba)) << name;
        const double e = matchedError(*store, tf, fs, img);
        std::printf("[ figures ] values %s (range %.3g to %.3g): ea against the reference, worst channel %.2e\n", name,
                    store->info().valueRange[0], store->info().valueRange[1], e);
        EXPECT_LT(e, 1e-3) << name;
        if (std::string(name) == "huge") sheetRow("extreme-values", *store, tf, frame(*store, "ea"));
    }
}

}  // namespace
}  // namespace svi::test
