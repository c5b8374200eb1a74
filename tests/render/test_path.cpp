// The path tracer against answers it must reach in expectation: the
// transmittance of a homogeneous box (closed form), the single-scattering
// limit (the independent reference's shadow-ray integral, the model pwi
// approximates) under a directional light, and under a point light inside
// the volume and an environment map with a small sun, and white furnaces
// (energy kept: exactly under the uniform environment, in expectation
// under a map, which is importance-sampled). The statistical
// checks compare means with bounds from the variance the renders themselves
// show (independent seeds), not with a loose fixed tolerance.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <glm/glm.hpp>
#include <memory>
#include <utility>

#include "gpu_fixture.h"
#include "illumination/spherical_harmonics.h"
#include "reference/model_reference.h"
#include "render/image_compare.h"
#include "render/progressive.h"
#include "render/renderer.h"
#include "sparse/errors.h"

namespace svi::test {
namespace {

class Path : public GpuTest {
protected:
    // The phantom 32³ in 16³ bricks (bricks of different majorants) under ct-soft.
    std::pair<std::unique_ptr<sparse::Store>, render::TransferFunction> phantom() {
        auto store = sceneStore("phantom", 32, 16);
        auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
        return {std::move(store), std::move(tf)};
    }

    render::FrameSettings frame(const sparse::Store& store, uint32_t w, uint32_t h) {
        auto fs = framed(store, illumination::pathTechnique(), w, h);
        return fs;
    }

    // Per pixel and channel, the mean over `batches` renders with seeds 1, 2, ...
    // and the standard error of that mean from their spread.
    struct Estimate {
        std::vector<double> mean, stderr_;
    };
    Estimate estimate(render::Renderer& r, render::FrameSettings fs, uint32_t batches) {
        Estimate e;
        std::vector<double> sum, sum2;
        for (uint32_t b = 0; b < batches; ++b) {
            fs.params.path.seed = b + 1;
            const auto img = r.render(fs);
            if (sum.empty()) sum.assign(img.rgba.size(), 0), sum2.assign(img.rgba.size(), 0);
            for (size_t i = 0; i < img.rgba.size(); ++i) sum[i] += img.rgba[i], sum2[i] += double(img.rgba[i]) * img.rgba[i];
        }
        const double n = batches;
        for (size_t i = 0; i < sum.size(); ++i) {
            const double m = sum[i] / n, var = std::max(0.0, (sum2[i] - n * m * m) / (n - 1));
            e.mean.push_back(m);
            e.stderr_.push_back(std::sqrt(var / n));
        }
        return e;
    }

    // Means against expected values: every pixel's t statistic, and one
    // pooled z over all pixels (what a small bias everywhere would move).
    struct Agreement {
        double pooledZ = 0, fractionOver4 = 0, relativeRmse = 0;
        size_t tested = 0;
    };
    static Agreement agree(const Estimate& e, const std::vector<double>& want, int channel) {
        Agreement a;
        double diff = 0, var = 0, d2 = 0, w2 = 0;
        size_t over = 0;
        for (size_t i = channel; i < want.size(); i += 4) {
            const double d = e.mean[i] - want[i];
            d2 += d * d;
            w2 += want[i] * want[i];
            if (e.stderr_[i] == 0) continue;
            ++a.tested;
            diff += d;
            var += e.stderr_[i] * e.stderr_[i];
            if (std::abs(d) > 4 * e.stderr_[i]) ++over;
        }
        a.pooledZ = var > 0 ? diff / std::sqrt(var) : 0;
        a.fractionOver4 = a.tested ? double(over) / a.tested : 0;
        a.relativeRmse = w2 > 0 ? std::sqrt(d2 / w2) : 0;

        return a;
    }

    void expectSingleScatteringAgrees(const sparse::Store& store, const render::TransferFunction& tf, uint32_t level,
                                      const std::vector<std::string>& lights);
};

// alpha estimates 1 − T, T = exp(−σt L) with L the chord of the pixel's ray
// through the box: delta tracking through the brick walk, with majorants a
// little above σt, must reach the closed form in expectation. The box spans
// 2 x 2 x 2 bricks, so rays cross brick faces.
TEST_F(Path, HomogeneousBoxTransmittance) {
    auto store = homogeneousStore(24, 1.0);
    const double alpha = 0.04;
    render::TransferFunction tf({{0, {0.6, 0.6, 0.6, alpha}}, {2, {0.6, 0.6, 0.6, alpha}}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 40, 32);
    fs.params.path.spp = 64;
    fs.params.path.bounces = 0;  // the camera ray only
    fs.lights = {illumination::parseLight("dir:0,-1,0:0")};
    const auto est = estimate(r, fs, 8);
    // The expected alpha from the independent reference (same camera, the box
    // with the volume's geometry), whose converged integral of a constant
    // medium is exp(−σt L).
    auto sfs = fs;
    sfs.technique = &illumination::eaTechnique();
    auto scene = reference::sceneOf(tf, sfs, 0, reference::Integration::Converged);
    const reference::DenseLevels dense(*store);
    const auto want = reference::render(dense, scene);
    const auto a = agree(est, want, 3);
    std::printf("[ figures ] path, homogeneous box, alpha over %zu pixels: pooled z %.2f, |t| > 4 in %.2f%%, "
                "relative RMSE %.3g\n",
                a.tested, a.pooledZ, 100 * a.fractionOver4, a.relativeRmse);
    ASSERT_GT(a.tested, 400u);
    EXPECT_LT(std::abs(a.pooledZ), 4.0);
    EXPECT_LT(a.fractionOver4, 0.03);
}

// path with one scattering event and no environment (ka = 0) under
// `lights`, against the independent reference's SingleScattering shading
// (shadow rays marched to the exit at Δref/4): the pooled z of colour and
// alpha within 4, |t| > 4 in at most 3 % of the pixels.
void Path::expectSingleScatteringAgrees(const sparse::Store& store, const render::TransferFunction& tf, uint32_t level,
                                        const std::vector<std::string>& lights) {
    render::Renderer r(ctx());
    streaming::PoolOptions po;
    po.level = level;
    r.setVolume(store, tf, po);
    auto fs = frame(store, 40, 36);
    fs.params.path.spp = 64;
    fs.params.path.bounces = 1;
    fs.material.ka = 0;
    std::string named;
    for (const auto& l : lights) {
        fs.lights.push_back(illumination::parseLight(l));
        named += (named.empty() ? "" : " ") + l;
    }
    const auto est = estimate(r, fs, 8);
    auto sfs = fs;
    sfs.technique = &illumination::eaTechnique();
    auto scene = reference::sceneOf(tf, sfs, level, reference::Integration::Converged);
    scene.shading = reference::Shading::SingleScattering;
    scene.substepsPerDeltaRef = 8;
    scene.shadowStep = 0.25;
    const reference::DenseLevels dense(store);
    const auto want = reference::render(dense, scene);
    for (int c : {0, 3}) {
        const auto a = agree(est, want, c);
        std::printf("[ figures ] path, single scattering under %s, level %u, channel %d over %zu pixels: pooled z %.2f, "
                    "|t| > 4 in %.2f%%, relative RMSE %.3g\n",
                    named.c_str(), level, c, a.tested, a.pooledZ, 100 * a.fractionOver4, a.relativeRmse);
        ASSERT_GT(a.tested, 200u);
        EXPECT_LT(std::abs(a.pooledZ), 4.0) << named << ", level " << level << ", channel " << c;
        EXPECT_LT(a.fractionOver4, 0.03) << named << ", level " << level << ", channel " << c;
    }
}

// One directional light, on the phantom, whose bricks and cells differ in
// majorant, at levels 0 and 1 (the pool's bricks a level up, each standing
// for 8 level-0 bricks: the majorant cells bound a coarser level's voxels).
// A wrong phase normalisation, irradiance, albedo weight or shadow-ray
// estimate moves the pooled z far beyond its bound.
TEST_F(Path, SingleScatteringConvergesToTheShadowRayIntegral) {
    auto [store, tf] = phantom();
    for (uint32_t level : {0u, 1u}) expectSingleScatteringAgrees(*store, tf, level, {"dir:-0.3,-1,-0.5"});
}

// The same with area lights: a 60-degree cone light and a sphere light
// (radius 8, at the phantom's corner), each direction drawn uniformly from
// the cone the light subtends. The reference averages its shadow rays over
// 64 directions spread evenly over each cone.
TEST_F(Path, AreaLightsConvergeToTheShadowRayIntegral) {
    auto [store, tf] = phantom();
    expectSingleScatteringAgrees(*store, tf, 0, {"cone:-0.3,-1,-0.5:60", "sphere:40,44,36:8:0.6"});
}

// White furnace: albedo 1, a uniform environment of radiance 1 and no other
// light. Every path whose camera ray scatters leaves with weight 1 and
// brings the environment back, so each pixel's colour equals its alpha
// exactly, under an isotropic and a forward-scattering phase.
TEST_F(Path, WhiteFurnaceKeepsEnergy) {
    auto store = sceneStore("phantom", 32, 16);
    const auto vr = store->info().valueRange;
    render::TransferFunction tf({{vr[0], {1, 1, 1, 0}}, {vr[1], {1, 1, 1, 0.3}}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    for (double g : {0.0, 0.6}) {
        auto fs = frame(*store, 32, 28);
        fs.params.path.spp = 32;
        fs.params.path.bounces = 1024;
        fs.params.phaseG = g;
        fs.material.ka = 1;
        fs.ambient = {1, 1, 1};
        fs.lights = {illumination::parseLight("dir:0,-1,0:0")};
        const auto img = r.render(fs);
        double worst = 0, alphaSum = 0;
        for (size_t i = 0; i < img.rgba.size(); i += 4) {
            alphaSum += img.rgba[i + 3];
            for (int c = 0; c < 3; ++c) worst = std::max(worst, double(std::abs(img.rgba[i + c] - img.rgba[i + 3])));
        }
        std::printf("[ figures ] path, white furnace, g %.1f: mean alpha %.3f, worst |C − alpha| %.3g\n", g,
                    alphaSum / (img.rgba.size() / 4), worst);
        EXPECT_GT(alphaSum, 0.1 * double(img.rgba.size() / 4));
        EXPECT_LE(worst, 1e-6);
    }
}

// A seed gives the same image bit for bit; another seed another image.
TEST_F(Path, SeedsAreReproducible) {
    auto [store, tf] = phantom();
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 24, 20);
    fs.params.path.spp = 4;
    fs.params.path.seed = 7;
    const auto a = r.render(fs), b = r.render(fs);
    fs.params.path.seed = 8;
    const auto c = r.render(fs);
    EXPECT_EQ(a.rgba, b.rgba);
    EXPECT_NE(a.rgba, c.rgba);
    EXPECT_GT(a.samplesTotal, 0u);
}

// Many samples per pixel average to what few do: lavapipe ends a shader
// invocation's loops after 65535 iterations in all, which cut one dispatch
// of 512 samples short (the image 16 % darker at 256 spp, 57 % at 1024 on
// the 48^3 phantom); the frame now runs in passes of 8 samples
// (Technique::framePasses).
TEST_F(Path, ManySamplesPerPixelAverageLikeFewBatches) {
    auto [store, tf] = phantom();
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 12, 12);
    fs.params.path.spp = 32;
    fs.params.path.bounces = 1;  // single scattering: lighter tails than long paths' roulette
    const Estimate few = estimate(r, fs, 8);
    fs.params.path.spp = 512;
    fs.params.path.seed = 99;
    const auto many = r.render(fs);
    // The sums' standard errors: the batches' mean has its spread's; a
    // 512-spp render has a 32-spp batch's variance (8 times the mean's) over 16.
    double a = 0, b = 0, varB = 0;
    for (size_t i = 0; i < many.rgba.size(); ++i) {
        if (i % 4 == 3) continue;
        a += many.rgba[i];
        b += few.mean[i];
        varB += few.stderr_[i] * few.stderr_[i];
    }
    const double sigma = std::sqrt(varB + varB * 8 / 16);
    std::printf("[ figures ] path, 12x12 pixels: summed radiance at 512 spp %.3f, over 8 x 32 spp %.3f ± %.3f (z %.2f)\n",
                a, b, sigma, (a - b) / sigma);
    // Measured z -3.2 (seed 1000: -1.5; eight batches' spread estimates the
    // error loosely); the cut dispatch was at z -100 and below.
    EXPECT_LT(std::abs(a - b), 5 * sigma);
}

TEST_F(Path, RefusesBadParameters) {
    auto [store, tf] = phantom();
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 8, 8);
    fs.params.path.spp = 1;
    fs.params.phaseG = 1.0;
    EXPECT_THROW(r.render(fs), InputError);
}

// A lat-long map (docs/rendering.md, "sh"): a sky brightening to the
// zenith over a darker ground, in colour, and one texel (sunI, sunJ) of
// radiance `sun`: a small bright light that only importance sampling finds
// (about 1/1000 of the sphere at 64 x 32).
std::shared_ptr<const illumination::sh::Environment> sunMap(uint32_t w, uint32_t h, uint32_t sunI, uint32_t sunJ,
                                                            float sun) {
    auto e = std::make_shared<illumination::sh::Environment>();
    e->width = w;
    e->height = h;
    e->name = "test sun";
    for (uint32_t j = 0; j < h; ++j)
        for (uint32_t i = 0; i < w; ++i) {
            const float up = 1.0f - float(j + 0.5f) / h;  // 1 at the zenith, 0 at the nadir
            e->texels.push_back(glm::vec3(0.3f + 0.5f * up, 0.25f + 0.3f * up, 0.2f) * (1.0f + 0.5f * float(i) / w));
        }
    e->texels[size_t(sunJ) * w + sunI] = glm::vec3(sun, 0.9f * sun, 0.7f * sun);
    return e;
}

// One scattering event under a point light inside the volume and an
// environment map with a small sun, no directional light: the estimate
// converges to ∫ T σt c (1/4π) ∫ T(ω) L_in(ω) dω dx, the independent
// reference's shadow rays from every sample point to each light and over
// the map (its texels cut 4 x 4). The medium is a homogeneous box, so that
// the reference's shadow rays are exact at any step and the comparison
// tests the map's sampling, its density and the point light's reach, each
// channel apart. The sun carries most of the map's light: drawn only by
// the phase, it would leave the image noisy far beyond the bound below.
TEST_F(Path, MapAndPointLightConvergeToTheShadowRayIntegral) {
    auto store = homogeneousStore(24, 1.0);
    const glm::dvec4 medium(0.9, 0.6, 0.3, 0.06);
    render::TransferFunction tf({{0, medium}, {2, medium}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 24, 20);
    fs.params.path.spp = 64;
    fs.params.path.bounces = 1;
    fs.params.environment = sunMap(16, 8, 5, 2, 150.0f);
    const auto g = render::geometryOf(store->info());
    illumination::Light lamp;
    lamp.kind = illumination::Light::Kind::Point;
    lamp.vector = g.boxMin + (g.boxMax - g.boxMin) * glm::dvec3(0.3, 0.65, 0.55);
    lamp.color = {0.4, 0.5, 0.6};
    fs.lights = {lamp};
    const auto est = estimate(r, fs, 8);
    auto sfs = fs;
    sfs.technique = &illumination::eaTechnique();
    auto scene = reference::sceneOf(tf, sfs, 0, reference::Integration::Converged);
    scene.shading = reference::Shading::SingleScattering;
    scene.substepsPerDeltaRef = 4;
    scene.shadowStep = 4;  // a constant medium: the midpoint rule is exact
    scene.sh.envSubdivision = 4;
    const reference::DenseLevels dense(*store);
    const auto want = reference::render(dense, scene);
    double noise = 0;
    size_t covered = 0;
    for (size_t i = 0; i < want.size(); i += 4)
        if (want[i] > 0) noise += est.stderr_[i] / want[i], ++covered;
    noise /= double(covered);
    std::printf("[ figures ] path, map with a sun and a point light inside, single scattering: mean relative "
                "standard error of red at 8 x 64 spp %.4f\n",
                noise);
    for (int c : {0, 1, 2, 3}) {
        const auto a = agree(est, want, c);
        std::printf("[ figures ] path, map and point light, channel %d over %zu pixels: pooled z %.2f, |t| > 4 in "
                    "%.2f%%, relative RMSE %.3g\n",
                    c, a.tested, a.pooledZ, 100 * a.fractionOver4, a.relativeRmse);
        ASSERT_GT(a.tested, 200u);
        EXPECT_LT(std::abs(a.pooledZ), 4.0) << "channel " << c;
        EXPECT_LT(a.fractionOver4, 0.03) << "channel " << c;
    }
    // Measured 0.071; with the map reached only by escaping paths (no
    // direction drawn from it), 0.47, and |t| > 4 in 19 % of the pixels.
    EXPECT_LT(noise, 0.12) << "the sun is drawn by importance";
}

// White furnace under a map: albedo 1 and a map of radiance 1 in every
// texel. Each path brings back 1 in expectation, now through two weighted
// strategies (a direction drawn from the map, the phase's escape), so the
// colour equals alpha up to noise: weights that do not sum to one, or a
// density off by a constant, move it by far more than the bound. (A
// density wrong in its shape over a constant map is not seen here: the
// test above, with its sun, sees that.)
TEST_F(Path, WhiteFurnaceUnderAMap) {
    auto store = sceneStore("phantom", 32, 16);
    const auto vr = store->info().valueRange;
    render::TransferFunction tf({{vr[0], {1, 1, 1, 0}}, {vr[1], {1, 1, 1, 0.3}}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto one = std::make_shared<illumination::sh::Environment>();
    one->width = 16;
    one->height = 8;
    one->texels.assign(16 * 8, glm::vec3(1));
    for (double g : {0.0, 0.6}) {
        auto fs = frame(*store, 32, 28);
        fs.params.path.spp = 16;
        fs.params.path.bounces = 1024;
        fs.params.phaseG = g;
        fs.params.environment = one;
        fs.lights = {illumination::parseLight("dir:0,-1,0:0")};
        // Per pixel, C − alpha over independent batches: its mean and spread.
        const uint32_t batches = 8;
        std::vector<double> sum, sum2;
        for (uint32_t b = 0; b < batches; ++b) {
            fs.params.path.seed = b + 1;
            const auto img = r.render(fs);
            sum.resize(img.rgba.size() / 4), sum2.resize(img.rgba.size() / 4);
            for (size_t i = 0; i < sum.size(); ++i) {
                const double d = (double(img.rgba[4 * i]) + img.rgba[4 * i + 1] + img.rgba[4 * i + 2]) / 3 - img.rgba[4 * i + 3];
                sum[i] += d, sum2[i] += d * d;
            }
        }
        double diff = 0, var = 0;
        size_t tested = 0;
        for (size_t i = 0; i < sum.size(); ++i) {
            const double m = sum[i] / batches, v = std::max(0.0, (sum2[i] - batches * m * m) / (batches - 1)) / batches;
            if (v == 0) continue;
            diff += m, var += v, ++tested;
        }
        const double z = diff / std::sqrt(var);
        std::printf("[ figures ] path, white furnace under a map, g %.1f: mean C − alpha %.2e over %zu pixels, "
                    "pooled z %.2f\n",
                    g, diff / double(tested), tested, z);
        ASSERT_GT(tested, 100u);
        EXPECT_LT(std::abs(z), 4.0) << "g " << g;
    }
}

// --target-error: batches until the error estimated from their spread
// reaches the target. The estimate is checked against what it estimates: a
// second run with other seeds differs from the first by sqrt(2) times the
// error of each (both unbiased, independent).
TEST_F(Path, TargetErrorIsReachedAndItsEstimateHonest) {
    auto [store, tf] = phantom();
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 32, 32);
    fs.params.path.spp = 8;
    const auto a = render::renderProgressive(r, fs, 0.05, 1u << 16);
    fs.params.path.seed = 1000;
    const auto b = render::renderProgressive(r, fs, 0.05, 1u << 16);
    const double measured = render::relativeRmse(a.frame.rgba, b.frame.rgba) / std::sqrt(2.0);
    std::printf("[ figures ] path --target-error 0.05: %u spp (%u batches), estimated %.4f / %.4f, measured %.4f\n",
                a.spp, a.batches, a.estimatedError, b.estimatedError, measured);
    EXPECT_TRUE(a.reached);
    EXPECT_LE(a.estimatedError, 0.05);
    EXPECT_GE(a.batches, render::kMinBatches);
    EXPECT_EQ(a.spp, a.batches * 8);
    // Each run's own error, as the pair measures it: near its estimate.
    const double estimate = std::hypot(a.estimatedError, b.estimatedError) / std::sqrt(2.0);
    EXPECT_GT(measured, 0.7 * estimate);
    EXPECT_LT(measured, 1.4 * estimate);
    ASSERT_EQ(a.variance.size(), 32u * 32u);
    double var = 0;
    for (float v : a.variance) var += v;
    EXPECT_GT(var, 0) << "the variance channel holds the estimate's terms";

    // Bit for bit: the same seed, the same batches, the same mean.
    fs.params.path.seed = 0;
    const auto again = render::renderProgressive(r, fs, 0.05, 1u << 16);
    EXPECT_EQ(again.frame.rgba, a.frame.rgba);
    // A cap below what the target needs: stopped there, and said so.
    const auto capped = render::renderProgressive(r, fs, 1e-4, 4 * 8);
    EXPECT_FALSE(capped.reached);
    EXPECT_EQ(capped.spp, 32u);
}

// How tight the majorants are: the mean sigma_t of each brick over its
// majorant. A transfer function of one opacity everywhere makes every
// brick's medium uniform: tight but for the 0.1 % margin. The phantom's
// bricks hold skull and air together: loose.
TEST_F(Path, MajorantTightnessIsReported) {
    auto [store, tf] = phantom();
    const auto range = store->info().valueRange;
    auto tightness = [&](const render::TransferFunction& t) {
        render::Renderer r(ctx());
        r.setVolume(*store, t);
        auto fs = frame(*store, 8, 8);
        fs.params.path.spp = 1;
        for (const auto& [name, value] : r.render(fs).cacheFigures)
            if (name == "majorant_tightness") return value;
        ADD_FAILURE() << "no majorant_tightness";
        return 0.0;
    };
    const double uniform = tightness(render::TransferFunction({{range[0], {1, 1, 1, 0.3}}, {range[1], {1, 1, 1, 0.3}}}));
    const double phantom = tightness(tf);
    std::printf("[ figures ] majorant tightness: uniform opacity %.4f, phantom ct-soft %.4f\n", uniform, phantom);
    EXPECT_NEAR(uniform, 1 / 1.001, 1e-3);
    EXPECT_GT(phantom, 0);
    EXPECT_LT(phantom, 0.5);
}

}  // namespace
}  // namespace svi::test
