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
#include "render/image_compare.h"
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

    // Renders `fs` with a streaming pool in `ledger` until it converges.
    render::FrameResult renderStreamed(render::Renderer& r, const sparse::Store& store,
                                       const render::TransferFunction& tf, streaming::MemoryBudget& ledger,
                                       const render::FrameSettings& fs) {
        streaming::PoolOptions po;
        po.memory = &ledger;
        po.stream = true;
        r.setVolume(store, tf, po);
        auto img = r.renderConverged(fs, 16);
        EXPECT_TRUE(img.converged);
        return img;
    }
    static double figure(const render::FrameResult& f, const std::string& name) {
        for (const auto& [n, value] : f.cacheFigures)
            if (n == name) return value;
        ADD_FAILURE() << "no figure " << name;
        return -1;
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
    // The same towards a point light at world position `light`, over the distance to it.
    VoxelErrors cacheAgainstPointShadowRays(render::Renderer& r, const reference::DenseLevels& dense,
                                            const render::TransferFunction& tf, const glm::dvec3& light, uint32_t stride) {
        const auto points = reference::controlPoints(tf);
        const auto map = reference::IndexToWorld::of(dense.info());
        return cacheErrors(r, illumination::pwiTechnique(), dense.info(), stride,
                           [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t) {
                               const glm::dvec3 d = light - map.world(p);
                               const double dist = glm::length(d);
                               if (dist < 1e-6) return 1.0;
                               return reference::transmittanceToLight(dense, points, r.pool().level(), p, d / dist,
                                                                      0.125, dist);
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
    // A point light inside, between voxel centres (index (11.3, 11.3, 11)):
    // T = exp(−σt |p_l − x|) along the column x = z = 11, the chain ending at
    // the light; its links start between voxel centres, where T_seg is
    // interpolated (across the kink of |p_l − y| at the light for the last).
    fs.lights = {illumination::parseLight("point:5.65,5.65,5.5")};
    r.render(fs);
    double worst = 0;
    int worstY = -1;
    const auto values = r.cache(illumination::pwiTechnique())->values(*pool.slotOf({0, 0, 0, 0}));
    for (int y = 0; y < 16; ++y) {
        const double got = values[12 + edge * (size_t(y + 1) + size_t(edge) * 12)];
        const double want = std::exp(-sigma * std::hypot(0.3, 11.3 - y) * 0.5);
        if (std::abs(got - want) > worst) worst = std::abs(got - want), worstY = y;
        if (y % 5 == 0 || y == 11)
            std::printf("[ figures ] pwi, point light inside a homogeneous medium, voxel y %d: %.6f, closed form %.6f\n", y,
                        got, want);
    }
    std::printf("[ figures ] pwi, point light inside a homogeneous medium: worst of 16 voxels %.3g (y %d)\n", worst,
                worstY);
    // Measured 9.5e-3, + 25 %: the interpolation across the kink.
    EXPECT_LT(worst, 0.012);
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

// A point light: each voxel's segment goes towards it over min(L, its
// distance), and the chain stops at the light. Outside the volume (above
// the front right) and inside it (at the centre, in the brain's soft
// tissue) the cache approaches shadow rays to the light as the directional
// one does (HomogeneousMediumHasTheClosedForm isolates the interpolation
// across the kink at the light). Bounds: the measured figures + 25 %.
TEST_F(Pwi, PointLightChainsApproachTheShadowRays) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    struct Case {
        const char* light;
        glm::dvec3 at;
        double cacheBound, imageBound;
    };
    const Case cases[] = {{"point:40,45,36", {40, 45, 36}, 0.018, 0.02},
                          {"point:15.5,15.5,15.5", {15.5, 15.5, 15.5}, 0.008, 0.01}};
    for (const Case& c : cases) {
        auto fs = frame(*store, 64, 56, c.light);
        fs.params.pwi.step = 0.5;
        const auto img = r.render(fs);
        EXPECT_GT(img.updateSeconds, 0);
        const auto e = cacheAgainstPointShadowRays(r, dense, tf, c.at, 5);
        const auto ref = reference::render(dense, reference::sceneOf(tf, fs, 0, reference::Integration::Segments));
        const auto ie = reference::compare(img.rgba, ref);
        std::printf("[ figures ] pwi, %s, segment 8, step 0.5: cache vs shadow rays over %llu voxels rms %.3g max %.3g; "
                    "image vs reference %s\n",
                    c.light, (unsigned long long)e.voxels, e.rms, e.max, ie.describe().c_str());
        EXPECT_GT(e.voxels, 1000u);
        EXPECT_LT(e.rms, c.cacheBound);
        EXPECT_LT(ie.worstRelativeRmse(), c.imageBound) << ie.describe();
        if (!(ie.worstRelativeRmse() < c.imageBound))
            ADD_FAILURE() << writeFailureImages(testName(), fs.width, fs.height, img.rgba, ref);
    }
}

// The Henyey-Greenstein phase weighs the light by the angle between the
// direction it travels and the view: the image against the reference's with
// the same g, for a light behind the volume (forward scattering brightens
// it) and a new g recomputes nothing (the phase is shading, not cache).
TEST_F(Pwi, HenyeyGreensteinPhaseMatchesTheReference) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 64, 56, "dir:0.4,0.2,1");
    fs.params.pwi.step = 0.25;
    const auto isotropic = r.render(fs);
    double sumIsotropic = 0;
    for (size_t i = 0; i < isotropic.rgba.size(); i += 4) sumIsotropic += isotropic.rgba[i];
    for (double g : {0.6, -0.4}) {
        fs.params.phaseG = g;
        const auto img = r.render(fs);
        EXPECT_EQ(img.updateSeconds, 0) << "a new phase keeps the caches";
        const auto ref = reference::render(dense, reference::sceneOf(tf, fs, 0, reference::Integration::Segments));
        const auto ie = reference::compare(img.rgba, ref);
        double sum = 0;
        for (size_t i = 0; i < img.rgba.size(); i += 4) sum += img.rgba[i];
        std::printf("[ figures ] pwi, g %g, light towards the eye: image vs reference %s; red sum %.4g vs isotropic %.4g\n", g,
                    ie.describe().c_str(), sum, sumIsotropic);
        EXPECT_LT(ie.worstRelativeRmse(), 0.012) << ie.describe();  // measured 9.5e-3 at g 0.6
        // Looking into the light, forward scattering (g > 0) sends more of it to the eye, backward less.
        if (g > 0) EXPECT_GT(sum, 1.5 * sumIsotropic);
        else EXPECT_LT(sum, 0.9 * sumIsotropic);
    }
}

// First-order in-scattering treated as emission (--pwi-scatter W): beside
// T_l the light cache holds S, the emission of the medium along the shadow
// ray composited towards x. In a homogeneous medium of colour c it is
// exactly c (1 − T_l) (each segment's is c (1 − T_seg), and the chain
// composites them); on the phantom S follows the reference's shadow rays as
// T_l does, and the image with W = 2 the reference's. W is shading's alone:
// a new weight recomputes nothing, turning it on recomputes both caches in
// four channels.
TEST_F(Pwi, InScatteringIsTheShadowRaysEmission) {
    {
        auto store = homogeneousStore(24, 0.5);
        const double alpha = 0.1;
        const glm::dvec3 c(0.5, 0.25, 1);
        render::TransferFunction tf({{0, {c.r, c.g, c.b, alpha}}, {2, {c.r, c.g, c.b, alpha}}});
        render::Renderer r(ctx());
        r.setVolume(*store, tf);
        auto fs = frame(*store, 8, 8, "dir:0,-1,0");
        fs.params.pwi.scatter = 1;
        r.render(fs);
        const auto& pool = r.pool().pool();
        const uint32_t edge = pool.layout().slotEdge;
        const auto values = r.cache(illumination::pwiTechnique())->values(*pool.slotOf({0, 0, 0, 0}));
        ASSERT_EQ(values.size(), size_t(edge) * edge * edge * 4);
        double worst = 0;
        for (int y : {3, 11}) {
            const float* v = values.data() + 4 * (12 + edge * (size_t(y + 1) + size_t(edge) * 12));
            const double T = std::exp(-std::log(1 / (1 - alpha)) / 0.5 * (23.5 - y) * 0.5);
            std::printf("[ figures ] pwi in-scattering in a homogeneous medium, voxel y %d: T %.6f S %.6f %.6f %.6f, "
                        "closed form T %.6f S %.6f %.6f %.6f\n",
                        y, v[0], v[1], v[2], v[3], T, c.r * (1 - T), c.g * (1 - T), c.b * (1 - T));
            worst = std::max({worst, std::abs(v[0] - T), std::abs(v[1] - c.r * (1 - T)), std::abs(v[2] - c.g * (1 - T)),
                              std::abs(v[3] - c.b * (1 - T))});
        }
        EXPECT_LT(worst, 1e-4);
    }
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    const auto points = reference::controlPoints(tf);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 64, 56, "dir:-0.3,-1,-0.5");
    fs.params.pwi.step = 0.25;
    const auto plain = r.render(fs);
    fs.params.pwi.scatter = 2;
    const auto img = r.render(fs);
    EXPECT_GT(img.updateSeconds, 0) << "in-scattering recomputes the caches";
    EXPECT_EQ(img.cacheBytes, 4 * plain.cacheBytes) << "in four channels";
    const glm::dvec3 toLight = -glm::normalize(glm::dvec3(-0.3, -1, -0.5));
    double sum = 0, worst = 0, sumRef = 0;
    const uint64_t n = forEachCacheTexel(
        r, illumination::pwiTechnique(), dense.info(), 1, 4, 5,
        [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t, const float* v) {
            const auto ray = reference::lightAlongRay(dense, points, r.pool().level(), p, toLight, 0.125);
            for (int c = 0; c < 3; ++c) {
                const double d = v[1 + c] - ray.emission[c];
                sum += d * d;
                sumRef += ray.emission[c] * ray.emission[c];
                worst = std::max(worst, std::abs(d));
            }
        });
    const double rms = std::sqrt(sum / (3.0 * n)), refRms = std::sqrt(sumRef / (3.0 * n));
    const auto ref = reference::render(dense, reference::sceneOf(tf, fs, 0, reference::Integration::Segments));
    const auto ie = reference::compare(img.rgba, ref);
    std::printf("[ figures ] pwi in-scattering, step 0.25: S vs the shadow rays' emission over %llu voxels rms %.3g "
                "(of rms S %.3g) max %.3g; image (W 2) vs reference %s\n",
                (unsigned long long)n, rms, refRms, worst, ie.describe().c_str());
    EXPECT_GT(refRms, 0.01) << "the phantom emits along its shadow rays";
    // Measured 1.24e-2 and 3.3e-3, + 25 %.
    EXPECT_LT(rms, 0.0155);
    EXPECT_LT(ie.worstRelativeRmse(), 0.0041) << ie.describe();
    double sumPlain = 0, sumLit = 0;
    for (size_t i = 0; i < img.rgba.size(); i += 4) sumPlain += plain.rgba[i], sumLit += img.rgba[i];
    EXPECT_GT(sumLit, sumPlain) << "in-scattering adds light";
    fs.params.pwi.scatter = 1;
    const auto weaker = r.render(fs);
    EXPECT_EQ(weaker.updateSeconds, 0) << "a new weight keeps the caches";
    EXPECT_NE(weaker.rgba, img.rgba);
}

// A streaming pool takes T_l from the light sweep (a directional light): every
// brick of the level in light order through walkBricks, its chains ending in
// the records of the neighbours nearer the light, the visible bricks' records
// loaded by the slots from the cache file (here the sweep's private one).
// No chain runs on the pool, and the cache approaches the shadow rays as
// the pool's own chains do on the resident pool, whose error it is measured
// beside; the converged image is the resident one's within the interpolation
// at brick faces. Bounds: the measured figures (docs/rendering.md) + 25 %.
TEST_F(Pwi, StreamingPoolTakesTheLightFromTheSweep) {
    auto store = sceneStore("phantom", 64, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    const glm::dvec3 toLight = -glm::normalize(glm::dvec3(-0.3, -1, -0.5));
    auto fs = frame(*store, 64, 56, "dir:-0.3,-1,-0.5");
    render::Renderer resident(ctx());
    resident.setVolume(*store, tf);
    const auto still = resident.render(fs);
    const auto own = cacheAgainstShadowRays(resident, dense, tf, toLight, 5);

    streaming::MemoryBudget ledger;
    render::Renderer r(ctx());
    const auto img = renderStreamed(r, *store, tf, ledger, fs);
    ASSERT_EQ(r.pool().level(), 0u);
    EXPECT_EQ(figure(img, "bricks_computed"), 0) << "no chain on the pool";
    EXPECT_GE(figure(img, "bricks_swept"), 64) << "every brick of level 0, empty ones too";
    // Each slot against the shadow rays through its own level (the
    // streaming pool keeps the top level's brick too).
    const auto points = reference::controlPoints(tf);
    const auto e = cacheErrors(r, illumination::pwiTechnique(), dense.info(), 5,
                               [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t level) {
                                   return reference::transmittanceToLight(dense, points, level, p, toLight, 0.125);
                               });
    const double ie = render::relativeRmse(img.rgba, still.rgba);
    // What the sweep held: its buffers and the walk's neighbourhood, the
    // same whatever the volume's size, within what the pool held back.
    const uint64_t held = ledger.peakByOwner().at("pwi light sweep") + ledger.peakByOwner().at("brick walk");
    std::printf("[ figures ] pwi light sweep, phantom 64^3 in 16^3 bricks: cache vs shadow rays over %llu voxels "
                "rms %.3g max %.3g (the resident pool's chains: rms %.3g max %.3g); converged image vs resident: "
                "relative RMSE %.3g; the sweep held %s\n",
                (unsigned long long)e.voxels, e.rms, e.max, own.rms, own.max, ie, sparse::formatBytes(held).c_str());
    EXPECT_GT(e.voxels, 10000u);
    EXPECT_LT(e.rms, 0.0155);
    EXPECT_LT(ie, 0.0018);
    EXPECT_LE(held, illumination::pwiTechnique().cacheFixedBytes(fs.params, store->info(), true));

    // A store 8 times as large in the same bricks: 8 times the bricks swept,
    // the same held.
    auto larger = sceneStore("phantom", 128, 16);
    streaming::MemoryBudget largerLedger;
    render::Renderer rl(ctx());
    const double swept =
        figure(renderStreamed(rl, *larger, tf, largerLedger, frame(*larger, 64, 56, "dir:-0.3,-1,-0.5")), "bricks_swept");
    const uint64_t largerHeld =
        largerLedger.peakByOwner().at("pwi light sweep") + largerLedger.peakByOwner().at("brick walk");
    std::printf("[ figures ] pwi light sweep, phantom 128^3: %.0f bricks swept, the sweep held %s\n", swept,
                sparse::formatBytes(largerHeld).c_str());
    EXPECT_GE(swept, 512) << "level 0 of 8^3 bricks";
    EXPECT_EQ(largerHeld, held);
}

// The sweep takes a point light too, outside the volume and inside it (the
// walk outwards from it by the L1 distance, a chain ending at the light), and
// in-scattering (records of T_l and S, the tail's S attenuated by the links
// before it): in each the streaming pool runs no chain, its cache approaches
// the shadow rays as the resident pool's does, measured beside it, and the
// converged image is the resident one's within the interpolation at brick
// faces. Bounds: the measured figures + 25 %.
TEST_F(Pwi, TheSweepTakesPointLightsAndInScattering) {
    auto store = sceneStore("phantom", 64, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    const auto points = reference::controlPoints(tf);
    const auto map = reference::IndexToWorld::of(dense.info());
    struct Case {
        const char* light;
        double scatter, cacheBound, imageBound;
    };
    const Case cases[] = {{"point:80,90,72", 0, 0.0175, 0.0019},
                          {"point:31.5,31.5,31.5", 0, 0.005, 0.00053},
                          {"dir:-0.3,-1,-0.5", 2, 0.0155, 0.00058}};
    for (const Case& c : cases) {
        const auto light = illumination::parseLight(c.light);
        auto want = [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t level) {
            if (light.kind == illumination::Light::Kind::Directional)
                return reference::transmittanceToLight(dense, points, level, p, -glm::normalize(light.vector), 0.125);
            const glm::dvec3 d = light.vector - map.world(p);
            const double dist = glm::length(d);
            return dist < 1e-6 ? 1.0 : reference::transmittanceToLight(dense, points, level, p, d / dist, 0.125, dist);
        };
        auto fs = frame(*store, 64, 56, c.light);
        fs.params.pwi.scatter = c.scatter;
        render::Renderer resident(ctx());
        resident.setVolume(*store, tf);
        const auto still = resident.render(fs);
        // T_l against the shadow rays (with in-scattering the first of a texel's four values).
        auto errors = [&](render::Renderer& rr) {
            VoxelErrors e;
            double sum = 0;
            e.voxels = forEachCacheTexel(rr, illumination::pwiTechnique(), dense.info(), 1, c.scatter > 0 ? 4 : 1, 5,
                                         [&](const glm::dvec3& p, const std::array<int64_t, 3>& voxel, uint32_t level,
                                             const float* v) {
                                             const double d = v[0] - want(p, voxel, level);
                                             sum += d * d;
                                             e.max = std::max(e.max, std::abs(d));
                                         });
            e.rms = e.voxels ? std::sqrt(sum / e.voxels) : 0;
            return e;
        };
        const auto own = errors(resident);

        streaming::MemoryBudget ledger;
        render::Renderer r(ctx());
        const auto img = renderStreamed(r, *store, tf, ledger, fs);
        const double computed = figure(img, "bricks_computed"), swept = figure(img, "bricks_swept");
        const auto e = errors(r);
        const double ie = render::relativeRmse(img.rgba, still.rgba);
        std::printf("[ figures ] pwi light sweep, %s, scatter %g: %.0f bricks swept; cache vs shadow rays rms %.3g max "
                    "%.3g (the resident pool's: rms %.3g max %.3g); converged image vs resident: relative RMSE %.3g\n",
                    c.light, c.scatter, swept, e.rms, e.max, own.rms, own.max, ie);
        EXPECT_EQ(computed, 0) << c.light << ": no chain on the pool";
        EXPECT_GE(swept, 64) << c.light;
        EXPECT_GT(e.voxels, 10000u) << c.light;
        EXPECT_LT(e.rms, c.cacheBound) << c.light;
        EXPECT_LT(ie, c.imageBound) << c.light;
    }
}

// The light and the parameters recompute the caches; the camera does not.
// One light only, and segments within a brick. Each update says what its
// two passes took (--stats: cache.pass_seconds), within the update's time.
TEST_F(Pwi, UpdatesOnLightChangeOnly) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = frame(*store, 16, 16, "dir:-0.3,-1,-0.5");
    const auto first = r.render(fs);
    EXPECT_GT(first.updateSeconds, 0);
    ASSERT_EQ(first.cachePassSeconds.size(), 2u);
    EXPECT_EQ(first.cachePassSeconds[0].first, "segments");
    EXPECT_EQ(first.cachePassSeconds[1].first, "chains");
    EXPECT_GT(first.cachePassSeconds[0].second, 0);
    EXPECT_GT(first.cachePassSeconds[1].second, 0);
    EXPECT_LE(first.cachePassSeconds[0].second + first.cachePassSeconds[1].second, first.updateSeconds);
    fs.camera.eye += glm::dvec3(3, 0, 0);
    const auto moved = r.render(fs);
    EXPECT_EQ(moved.updateSeconds, 0) << "a new camera keeps the caches";
    EXPECT_TRUE(moved.cachePassSeconds.empty()) << "and runs no pass";
    fs.lights = {illumination::parseLight("dir:0.3,-1,-0.5")};
    EXPECT_GT(r.render(fs).updateSeconds, 0) << "a new light direction recomputes them";
    fs.lights = {illumination::parseLight("point:1,2,3")};
    EXPECT_GT(r.render(fs).updateSeconds, 0) << "a point light recomputes them";
    fs.lights = {illumination::parseLight("point:1,2,4")};
    EXPECT_GT(r.render(fs).updateSeconds, 0) << "so does its new position";
    fs.lights = {illumination::parseLight("point:1,2,4"), illumination::parseLight("dir:0,-1,0")};
    EXPECT_THROW(r.render(fs), InputError) << "two lights";
    fs.lights = {illumination::parseLight("dir:0,-1,0")};
    fs.params.pwi.segment = 17;
    EXPECT_THROW(r.render(fs), InputError) << "a segment longer than a 16^3 brick";
}

}  // namespace
}  // namespace svi::test
