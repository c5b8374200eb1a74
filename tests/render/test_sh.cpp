// Spherical-harmonic visibility against the independent reference: the
// basis against one built another way, the cache's coefficients and the
// image at matched parameters (local visibility, texel spacing 1), closed
// forms in a homogeneous medium, the error of every band count and of local
// and global visibility against the exact sphere integral, and what a light
// or parameter change recomputes.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <glm/glm.hpp>
#include <numbers>
#include <map>
#include <random>
#include <tuple>

#include "cache_voxels.h"
#include "gpu_fixture.h"
#include "illumination/spherical_harmonics.h"
#include "reference/model_reference.h"
#include "sparse/errors.h"
#include "test_util.h"
#include "render/image_compare.h"
#include "render/image_io.h"
#include "render/renderer.h"
#include "sparse/slab_source.h"
#include "sparse/store.h"
#include "streaming/memory_budget.h"

namespace svi::test {
namespace {

const double kSqrt4Pi = std::sqrt(4 * std::numbers::pi);

// A lat-long map: a soft sky (low frequency) and, where `sun` is set, a
// small bright disc of 12° radius around `sunDir` (high frequency), 32 x 16
// texels (the exact integral's quadrature directions).
std::shared_ptr<const illumination::sh::Environment> testEnvironment(bool sun, glm::dvec3 sunDir = {0.3, 0.8, 0.52}) {
    auto e = std::make_shared<illumination::sh::Environment>();
    e->width = 32;
    e->height = 16;
    e->name = sun ? "test sky with sun" : "test sky";
    sunDir = glm::normalize(sunDir);
    for (uint32_t j = 0; j < e->height; ++j)
        for (uint32_t i = 0; i < e->width; ++i) {
            const double theta = std::numbers::pi * (j + 0.5) / e->height, phi = 2 * std::numbers::pi * (i + 0.5) / e->width;
            const glm::dvec3 w(std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi));
            glm::dvec3 L = glm::dvec3(0.4, 0.5, 0.7) + 0.3 * w.y * glm::dvec3(1, 1, 1);
            if (sun && glm::dot(w, sunDir) > std::cos(12 * std::numbers::pi / 180)) L += glm::dvec3(20.0);
            e->texels.push_back(glm::vec3(L));
        }
    return e;
}

class Sh : public GpuTest {
protected:
    render::FrameSettings shFrame(const sparse::Store& store, uint32_t w, uint32_t h) {
        auto fs = framed(store, illumination::shTechnique(), w, h);
        fs.params.keepCacheValues = true;
        auto& sh = fs.params.sh;
        sh.bands = 4;
        sh.radius = 6;
        sh.step = 0.5;
        sh.directions = 48;
        sh.spacing = 1;
        sh.global = false;
        return fs;
    }
};

// The renderer's basis equals the reference's, built from associated
// Legendre functions instead of polynomials; the two projections of one map
// agree; a constant map projects onto Y_0 alone.
TEST(ShBasis, MatchesAnIndependentConstruction) {
    std::mt19937 rng(7);
    std::normal_distribution<double> n;
    double worst = 0;
    for (int t = 0; t < 500; ++t) {
        const glm::dvec3 w = glm::normalize(glm::dvec3(n(rng), n(rng), n(rng)));
        const auto a = illumination::sh::basis(w);
        const auto b = reference::shBasis(4, w);
        for (size_t k = 0; k < 16; ++k) worst = std::max(worst, std::abs(a[k] - b[k]));
    }
    EXPECT_LT(worst, 1e-12);

    const auto env = testEnvironment(true);
    reference::ShModel m;
    m.bands = 4;
    m.envWidth = env->width;
    m.envHeight = env->height;
    for (const auto& t : env->texels) m.environment.push_back(glm::dvec3(t));
    const auto want = reference::shLight(m, {}, 1, {1, 1, 1});
    const auto got = illumination::sh::project(*env);
    double diff = 0;
    for (size_t k = 0; k < 16; ++k)
        for (int c = 0; c < 3; ++c) diff = std::max(diff, std::abs(got[c][k] - want[k][c]) / (1 + std::abs(want[k][c])));
    EXPECT_LT(diff, 1e-6);

    // Known failure (ringing): truncated to few bands, the small bright sun
    // overshoots around itself and goes negative on the far side.
    for (uint32_t bands : {2u, 3u, 4u}) {
        double lo = 1e30, hi = -1e30;
        for (int t = 0; t < 4000; ++t) {
            const glm::dvec3 w = glm::normalize(glm::dvec3(n(rng), n(rng), n(rng)));
            const auto y = illumination::sh::basis(w);
            double L = 0;
            for (uint32_t k = 0; k < bands * bands; ++k) L += got[0][k] * y[k];
            lo = std::min(lo, L);
            hi = std::max(hi, L);
        }
        std::printf("[ figures ] sky with a 12-degree sun of radiance 20 at %u bands: radiance from %.3f to %.3f "
                    "(the map: 0.1 to 21.0)\n", bands, lo, hi);
        EXPECT_LT(lo, 0) << "ringing: the truncated sun goes negative somewhere";
    }

    illumination::sh::Environment one{64, 32, std::vector<glm::vec3>(64 * 32, glm::vec3(1)), "one"};
    const auto c1 = illumination::sh::project(one);
    // The midpoint rule over 32 rows of θ: relative error ~ (π/32)²/24.
    EXPECT_NEAR(c1[0][0], kSqrt4Pi, 1e-3 * kSqrt4Pi);
    for (size_t k = 1; k < 16; ++k) EXPECT_NEAR(c1[0][k], 0, 1e-2) << "k " << k;
}

// A lat-long EXR is read as radiance (RGB; alpha ignored); what cannot be
// one is refused naming the file and the field.
TEST(ShEnvironment, ReadsMapsAndRefusesBadOnes) {
    ScratchDir dir;
    std::vector<float> rgba(8 * 4 * 4, 0.5f);
    rgba[4 * 9 + 1] = 2.0f;  // texel (1, 1), green
    const std::string good = dir.file("good.exr");
    render::writeExr(good, 8, 4, rgba, {});
    const auto env = render::readEnvironment(good);
    ASSERT_EQ(env->width, 8u);
    ASSERT_EQ(env->height, 4u);
    EXPECT_EQ(env->texels[9], glm::vec3(0.5f, 2.0f, 0.5f));
    EXPECT_EQ(env->name, good);
    auto refused = [&](const std::string& path, const std::string& field) {
        try {
            render::readEnvironment(path);
            ADD_FAILURE() << path << " was accepted";
        } catch (const InputError& e) {
            EXPECT_EQ(e.file(), path);
            EXPECT_EQ(e.field(), field) << e.what();
        }
    };
    refused(dir.file("missing.exr"), "file");
    const std::string text = dir.file("text.exr");
    std::FILE* f = std::fopen(text.c_str(), "w");
    std::fputs("not an image", f);
    std::fclose(f);
    refused(text, "file");
    const std::string tiny = dir.file("tiny.exr");
    render::writeExr(tiny, 2, 1, std::vector<float>(8, 1.0f), {});
    refused(tiny, "dataWindow");
    for (float bad : {-1.0f, std::nanf(""), INFINITY}) {
        auto b = rgba;
        b[4 * 5 + 2] = bad;
        const std::string p = dir.file("bad.exr");
        render::writeExr(p, 8, 4, b, {});
        refused(p, "pixel 5,0");
    }
}

// Deep inside a homogeneous medium every direction sees exp(−σt R): the
// local coefficients are √(4π) e^(−σt R) δ_k0. The global visibility there
// is the mean of exp(−σt d(w)) over the distance d to the box's faces.
// As lao's (Lao.PassesPastTheDriversLoopLimitAreRefused): an update pass of
// more directions times steps than lavapipe runs in one invocation would
// leave the cache cut short (4096 directions of 64 steps gave a third of
// 1024's light), so there it is refused naming --sh-directions.
TEST_F(Sh, PassesPastTheDriversLoopLimitAreRefused) {
    auto store = sceneStore("phantom", 16, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    auto fs = shFrame(*store, 8, 8);
    fs.params.sh.radius = 16;
    fs.params.sh.step = 0.25;
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    fs.params.sh.directions = 256;  // 256 x 66 + 64 iterations: within the limit
    EXPECT_NO_THROW(r.render(fs));
    fs.params.sh.directions = 1024;
    if (ctx().loopLimit()) {
        try {
            r.render(fs);
            ADD_FAILURE() << "1024 directions of 64 steps rendered past the loop limit";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("--sh-directions"), std::string::npos) << e.what();
        }
    } else {
        EXPECT_NO_THROW(r.render(fs));
    }
}

TEST_F(Sh, HomogeneousMediumHasTheClosedForm) {
    auto store = homogeneousStore(48, 0.5);
    const double alpha = 0.1;
    render::TransferFunction tf({{0, {1, 1, 1, alpha}}, {2, {1, 1, 1, alpha}}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = shFrame(*store, 8, 8);
    fs.params.sh.radius = 8;
    fs.params.sh.step = 1;
    fs.params.sh.directions = 64;
    fs.params.sh.spacing = 2;  // the footprint (±1 voxel) and R stay inside the medium
    const auto& pool = r.pool().pool();
    for (bool global : {false, true}) {
        fs.params.sh.global = global;
        r.render(fs);
        // Texel 5 of brick (1, 1, 1) per axis: level voxel 16 + 2 (5 − 1) + 1/2 = 24.5.
        const auto slot = pool.slotOf({0, 1, 1, 1});
        ASSERT_TRUE(slot);
        const auto values = r.cache(illumination::shTechnique())->values(*slot);
        const uint32_t edge = 16 / 2 + 2;
        ASSERT_EQ(values.size(), size_t(edge) * edge * edge * 16);
        const float* v = values.data() + (5 + edge * (5 + size_t(edge) * 5)) * 16;
        double want0;
        if (!global) {
            want0 = std::pow(1 - alpha, 8);  // σt R = −ln(1 − α) / Δref · 8 Δref
        } else {
            const reference::DenseLevels dense(*store);
            reference::ShModel m;
            want0 = reference::shTruth(dense, reference::controlPoints(tf), 0, glm::dvec3(24.5), m, true, {}, 1, {1, 1, 1}).x;
        }
        double rest = 0;
        for (int k = 1; k < 16; ++k) rest = std::max(rest, std::abs(double(v[k])));
        std::printf("[ figures ] sh %s visibility in a homogeneous medium: V_0/sqrt(4 pi) %.6f, closed form %.6f, "
                    "max |V_k>0| %.2e\n",
                    global ? "global" : "local", v[0] / kSqrt4Pi, want0, rest);
        // Local: snorm16 rounding (1.1e-4 of √(4π)). Global: chaining the
        // local expansion 3-4 times (measured 4e-3).
        EXPECT_NEAR(v[0] / kSqrt4Pi, want0, global ? 1e-2 : 2e-4);
        // Y_k>0 over 64 Fibonacci directions sums to nearly 0.
        EXPECT_LT(rest, global ? 0.1 : 2e-2);
    }
}

// At matched parameters (local visibility, the same directions, segments,
// offsets and footprint starts) the cache equals the reference's
// coefficients texel by texel, and the image the reference image shaded
// with them: an environment, a directional and a point light together.
// 16 and 8 bits at texel spacing 1, and 16 bits at the default spacing 4.
TEST_F(Sh, CacheAndImageMatchTheReference) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    const auto points = reference::controlPoints(tf);
    for (const auto& [bits, spacing] : {std::pair{16u, 1u}, std::pair{8u, 1u}, std::pair{16u, 4u}}) {
        auto fs = shFrame(*store, 48, 40);
        fs.params.sh.bits = bits;
        fs.params.sh.spacing = spacing;
        fs.params.environment = testEnvironment(false);
        illumination::Light sun, lamp;
        sun.vector = glm::normalize(glm::dvec3(-0.3, -1, -0.5));
        sun.color = {0.8, 0.7, 0.6};
        lamp.kind = illumination::Light::Kind::Point;
        lamp.vector = {40, 10, 16};
        lamp.color = {0.3, 0.3, 0.4};
        fs.lights = {sun, lamp};
        const auto frame = r.render(fs);
        EXPECT_GT(frame.updateSeconds, 0);
        EXPECT_EQ(frame.cacheBricks, frame.bricksResident);
        const auto model = reference::shModelOf(fs.params);
        double worst = 0, sum = 0;
        const uint64_t texels = forEachCacheTexel(
            r, illumination::shTechnique(), dense.info(), spacing, 16, spacing == 1 ? 5 : 1,
            [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t level, const float* got) {
                const double m = std::ldexp(1.0, int(level));
                // The rays sample the field the page table shows: the pool's level.
                const auto want =
                    reference::shTexelCoefficients(dense, points, level, r.pool().level(), (p - (m - 1) / 2) / m, model);
                for (size_t k = 0; k < want.size(); ++k) {
                    const double d = got[k] - want[k];
                    worst = std::max(worst, std::abs(d));
                    sum += d * d;
                }
            });
        std::printf("[ figures ] sh %u-bit local cache, spacing %u, vs matched reference: %llu texels, rms %.3g, max %.3g\n",
                    bits, spacing, (unsigned long long)texels, std::sqrt(sum / (16.0 * texels)), worst);
        EXPECT_GT(texels, spacing == 1 ? 2000u : 500u);
        // Half a quantum of √(4π)/32767 (5.4e-5) or √(4π)/127 (1.4e-2), plus 32-bit sums.
        EXPECT_LT(worst, bits == 16 ? 2e-4 : 1.5e-2);
        const auto ref = reference::render(dense, reference::sceneOf(tf, fs, 0, reference::Integration::Segments));
        const auto ie = reference::compare(frame.rgba, ref);
        std::printf("[ figures ] sh %u-bit image, spacing %u, vs matched reference: %s\n", bits, spacing, ie.describe().c_str());
        EXPECT_LE(ie.worstRelativeRmse(), bits == 16 ? 1e-3 : 2e-2) << ie.describe();
    }
}

// --sh-progressive: a whole new cache comes first from a quarter of the
// directions (their own spherical Fibonacci set), and the next frame
// refines it with all of them. The first local cache is the reference's at
// a quarter of the directions (12 of 48), the second at all of them, and
// the image of a plain render bit for bit; a converging render takes the
// two frames and stops.
TEST_F(Sh, ProgressiveCacheRefinesInTheNextFrame) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    const auto points = reference::controlPoints(tf);
    auto fs = shFrame(*store, 40, 32);
    fs.params.sh.spacing = 4;
    fs.params.sh.global = false;  // the local cache is the one shown and checked
    fs.params.environment = testEnvironment(false);
    render::Renderer r(ctx()), plain(ctx());
    r.setVolume(*store, tf);
    plain.setVolume(*store, tf);
    const auto full = plain.render(fs);
    auto againstReference = [&](uint32_t directions) {
        auto params = fs.params;
        params.sh.directions = directions;
        const auto model = reference::shModelOf(params);
        double worst = 0;
        forEachCacheTexel(r, illumination::shTechnique(), dense.info(), 4, 16, 1,
                          [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t level, const float* got) {
                              const double m = std::ldexp(1.0, int(level));
                              const auto want = reference::shTexelCoefficients(dense, points, level, r.pool().level(),
                                                                               (p - (m - 1) / 2) / m, model);
                              for (size_t k = 0; k < want.size(); ++k) worst = std::max(worst, std::abs(got[k] - want[k]));
                          });
        return worst;
    };
    fs.params.sh.progressive = true;
    const auto first = r.render(fs);
    EXPECT_TRUE(first.cacheRefining);
    EXPECT_FALSE(first.converged) << "a frame on the coarse cache is not final";
    const double e1 = againstReference(fs.params.sh.directions / 4);
    const auto second = r.render(fs);
    EXPECT_FALSE(second.cacheRefining);
    EXPECT_GT(second.updateSeconds, 0) << "the refinement";
    const double e2 = againstReference(fs.params.sh.directions);
    std::printf("[ figures ] sh progressive: first cache (%u directions) in %.3f s, max %.3g from the reference's; "
                "refined (%u) in %.3f s, max %.3g\n",
                fs.params.sh.directions / 4, first.updateSeconds, e1, fs.params.sh.directions, second.updateSeconds, e2);
    EXPECT_LT(e1, 2e-4);
    EXPECT_LT(e2, 2e-4);
    expectRefinedInTheNextFrame(ctx(), *store, tf, r, fs, first, second, full);
}

// The error against the exact sphere integral (1/4π) ∫ V L_in dω, the true
// V the transmittance over R (local) or to the volume's exit (global), for
// 2, 3 and 4 bands, under a soft sky and under the sky with a small bright
// sun (where truncation rings), at the default texel spacing 4 and at 1.
TEST_F(Sh, ErrorAgainstTheExactIntegral) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    const auto points = reference::controlPoints(tf);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    struct Row {
        bool sun, global;
        uint32_t spacing, bands;
        double rel;
    };
    std::vector<Row> rows;
    // Visibility is computed once per spacing and band count: the
    // environment and the local/global switch change no cache.
    std::map<std::tuple<uint32_t, bool, bool>, std::vector<glm::dvec3>> truths;  // per texel visited
    for (uint32_t spacing : {1u, 4u})
        for (uint32_t bands : {2u, 3u, 4u})
            for (bool global : {false, true})
                for (bool sun : {false, true}) {
                    auto fs = shFrame(*store, 8, 8);
                    fs.params.sh.bands = bands;
                    fs.params.sh.spacing = spacing;
                    fs.params.sh.global = global;
                    fs.params.environment = testEnvironment(sun);
                    r.render(fs);
                    const auto model = reference::shModelOf(fs.params);
                    const auto L = reference::shLight(model, {}, 1, {1, 1, 1});
                    auto& truth = truths[{spacing, global, sun}];
                    const bool first = truth.empty();
                    double e2 = 0, t2 = 0;
                    size_t n = 0;
                    forEachCacheTexel(
                        r, illumination::shTechnique(), dense.info(), spacing, 4 * ((bands * bands + 3) / 4),
                        spacing == 1 ? 211 : 23, [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t, const float* v) {
                            glm::dvec3 got(0.0);
                            for (size_t k = 0; k < L.size(); ++k) got += double(v[k]) * L[k] / (4 * std::numbers::pi);
                            if (first)
                                truth.push_back(
                                    reference::shTruth(dense, points, r.pool().level(), p, model, global, {}, 1, {1, 1, 1}));
                            const glm::dvec3 want = truth.at(n++), d = got - want;
                            e2 += glm::dot(d, d);
                            t2 += glm::dot(want, want);
                        });
                    rows.push_back({sun, global, spacing, bands, std::sqrt(e2 / t2)});
                    std::printf("[ figures ] sh vs exact integral: %s, spacing %u, %s, %u bands: relative rms %.4f (%zu texels)\n",
                                sun ? "sky+sun" : "sky", spacing, global ? "global" : "local", bands, rows.back().rel, n);
                }
    // The reference's own error and time: its midpoint rule at Δref/8 against
    // Δref/16 on the first 40 texels of the last row (spacing 4, global, the
    // sun; the cache is still that row's). Its quadrature is the map's own
    // texels, exact for the map as given.
    {
        const auto& truth = truths[{4, true, true}];
        auto fs = shFrame(*store, 8, 8);
        fs.params.environment = testEnvironment(true);
        const auto model = reference::shModelOf(fs.params);
        double worst = 0;
        size_t n = 0;
        const auto t0 = std::chrono::steady_clock::now();
        forEachCacheTexel(r, illumination::shTechnique(), dense.info(), 4, 16, 23,
                          [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t, const float*) {
                              if (n >= 40) return;
                              const glm::dvec3 fine = reference::shTruth(dense, points, r.pool().level(), p, model, true,
                                                                         {}, 1, {1, 1, 1}, 1.0 / 16);
                              worst = std::max(worst, glm::length(truth.at(n++) - fine) / glm::length(fine));
                          });
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("[ figures ] sh reference: Δref/8 against Δref/16, worst relative difference %.2e over %zu texels; "
                    "%.0f ms per texel at Δref/16 (512 directions to the volume's exit)\n",
                    worst, n, 1000 * seconds / std::max<size_t>(n, 1));
        EXPECT_LT(worst, 1e-3);
    }
    auto at = [&](bool sun, bool global, uint32_t spacing, uint32_t bands) {
        for (const auto& row : rows)
            if (row.sun == sun && row.global == global && row.spacing == spacing && row.bands == bands) return row.rel;
        ADD_FAILURE() << "no row";
        return 1.0;
    };
    for (const auto& row : rows) {
        // Bounds about 1.3 times the measured errors (docs/rendering.md).
        const double bound = row.global ? (row.bands == 2 ? 0.16 : 0.12) : (row.spacing == 1 ? 0.045 : 0.055);
        EXPECT_LT(row.rel, bound) << (row.sun ? "sun " : "sky ") << (row.global ? "global " : "local ") << row.spacing
                                  << " " << row.bands;
    }
    // Under the sun at spacing 1 truncation dominates: more bands, less error.
    EXPECT_LT(at(true, false, 1, 4), at(true, false, 1, 3));
    EXPECT_LT(at(true, false, 1, 3), at(true, false, 1, 2));
    // The global chain reads the local expansion in each direction: 2 bands blur it.
    EXPECT_LT(at(false, true, 1, 3), at(false, true, 1, 2));
}

// Area lights (docs/rendering.md, "sh"): a cone light (a distant disc) and a
// sphere light spread their intensity over the directions they subtend,
// which scales each band of the light's coefficients (Funk-Hecke). The image
// matches the reference's, which integrates the Legendre polynomials
// numerically; small ones give the directional and point light's image; a
// 30-degree cone's differs from it.
TEST_F(Sh, AreaLightsMatchTheReference) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = shFrame(*store, 48, 40);
    fs.params.environment = testEnvironment(false);
    auto withLights = [&](double coneDegrees, double sphereRadius) {
        fs.lights = {illumination::parseLight("dir:-0.3,-1,-0.5:0.8"), illumination::parseLight("point:40,10,16:0.4")};
        fs.lights[0].spread = coneDegrees * std::numbers::pi / 180;
        fs.lights[1].spread = sphereRadius;
        return r.render(fs);
    };
    const auto area = withLights(30, 12);
    const auto ref = reference::render(dense, reference::sceneOf(tf, fs, 0, reference::Integration::Segments));
    const auto e = reference::compare(area.rgba, ref);
    std::printf("[ figures ] sh with a 30-degree cone light and a sphere light of radius 12, image vs matched reference: %s\n",
                e.describe().c_str());
    EXPECT_LE(e.worstRelativeRmse(), 1e-3) << e.describe();
    const auto delta = withLights(0, 0), small = withLights(0.5, 0.05);
    const double toSmall = render::relativeRmse(small.rgba, delta.rgba), toArea = render::relativeRmse(area.rgba, delta.rgba);
    std::printf("[ figures ] sh: a 0.5-degree cone and a sphere of radius 0.05 against the directional and point lights: "
                "%.2e; the 30-degree cone and radius 12: %.2e\n",
                toSmall, toArea);
    EXPECT_LT(toSmall, 1e-4);
    EXPECT_GT(toArea, 1e-2);
}

// Against the exact integral of the visibility over the cone (the
// reference's T to the light along 64 directions spread over it), per cache
// texel: a wider light is smoother, so fewer bands represent it, and its
// truncation error at 2 bands is below the directional light's.
TEST_F(Sh, AreaLightsRingLessThanDirectionalOnes) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    const auto points = reference::controlPoints(tf);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    std::map<std::pair<uint32_t, int>, double> err;  // (bands, degrees) -> relative rms
    for (uint32_t bands : {2u, 4u}) {
        auto fs = shFrame(*store, 8, 8);
        fs.params.sh.bands = bands;
        r.render(fs);
        const auto model = reference::shModelOf(fs.params);
        for (int degrees : {0, 30, 60}) {
            reference::Light l;
            l.vector = glm::normalize(glm::dvec3(-0.3, -1, -0.5));
            l.spread = degrees * std::numbers::pi / 180;
            const auto L = reference::shLight(model, {l}, 0, {1, 1, 1});
            double e2 = 0, t2 = 0;
            size_t n = 0;
            forEachCacheTexel(r, illumination::shTechnique(), dense.info(), 1, 4 * ((bands * bands + 3) / 4), 211,
                              [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t, const float* v) {
                                  double got = 0;
                                  for (size_t k = 0; k < L.size(); ++k) got += double(v[k]) * L[k].x / (4 * std::numbers::pi);
                                  const double want =
                                      reference::shTruth(dense, points, r.pool().level(), p, model, false, {l}, 0, {1, 1, 1}).x;
                                  e2 += (got - want) * (got - want);
                                  t2 += want * want;
                                  ++n;
                              });
            err[{bands, degrees}] = std::sqrt(e2 / t2);
            std::printf("[ figures ] sh local visibility, %u bands, a %d-degree cone light: relative rms %.4f against the "
                        "exact integral over the cone (%zu texels)\n",
                        bands, degrees, err[{bands, degrees}], n);
            EXPECT_GT(n, 50u);
        }
    }
    auto at = [&](uint32_t bands, int degrees) { return err[{bands, degrees}]; };
    EXPECT_LT(at(2, 60), at(2, 0));
    EXPECT_LT(at(2, 30), at(2, 0));
    EXPECT_LT(at(4, 30), at(2, 30));
}

// Known failure (light leaking through thin occluders): a one-voxel plate
// of opacity 0.95 (0.19 transmitted through its trilinear profile) under a
// light from straight above. Light leaks through it at texel spacing 1: the
// visibility's sharp edge truncated to 4 bands and sampled by 32
// directions. Shading clamps what ringing makes negative.
TEST_F(Sh, ThinOccluderLeaksBoundedLight) {
    sparse::VolumeInfo vi;
    vi.dims = {32, 32, 32};
    vi.type = sparse::ValueType::F32;
    vi.sourceFormat = "generated";
    std::vector<float> voxels(32 * 32 * 32, 0.0f);
    for (int z = 2; z < 30; ++z)
        for (int x = 2; x < 30; ++x) voxels[x + 32 * (20 + 32 * z)] = 1.0f;  // the plate at y = 20
    auto src = sparse::memorySource(vi, std::as_bytes(std::span(voxels)));
    sparse::WriteOptions wo;
    wo.brickSize = 16;
    const std::string path = scratch_.file("plate.vdb");
    sparse::writeStore(*src, path, wo);
    auto store = sparse::Store::open(path);
    render::TransferFunction tf({{0, {1, 1, 1, 0}}, {1, {1, 1, 1, 0.95}}});
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    const glm::dvec3 up(0, 1, 0);
    const auto points = reference::controlPoints(tf);
    std::map<uint32_t, double> leak;
    for (uint32_t spacing : {1u, 4u}) {
        auto fs = shFrame(*store, 32, 32);
        fs.params.sh.spacing = spacing;
        fs.params.sh.global = true;
        fs.params.sh.directions = 32;
        fs.params.environment = testEnvironment(true, up);
        const auto frame = r.render(fs);
        for (float c : frame.rgba) ASSERT_GE(c, 0.0f);
        const auto y = illumination::sh::basis(up);
        double sum = 0, truth = 0;
        int count = 0;
        forEachCacheTexel(r, illumination::shTechnique(), dense.info(), spacing, 16, 1,
                          [&](const glm::dvec3& p, const std::array<int64_t, 3>&, uint32_t level, const float* v) {
                              // texels 1 to 3 voxels below the plate, away from its edges
                              if (level != 0 || p.y < 17 || p.y > 19 || p.x < 8 || p.x > 24 || p.z < 8 || p.z > 24) return;
                              double V = 0;
                              for (int k = 0; k < 16; ++k) V += v[k] * y[k];
                              sum += V;
                              reference::ShModel m;
                              truth += reference::shTruth(dense, points, 0, p, m, true, {{true, -up, {1, 1, 1}}}, 0,
                                                          {0, 0, 0}).x;
                              ++count;
                          });
        ASSERT_GT(count, 0);
        leak[spacing] = sum / count - truth / count;
        std::printf("[ figures ] sh thin plate, spacing %u: visibility towards the light below it %.3f, true %.3f "
                    "(%d texels)\n", spacing, sum / count, truth / count, count);
    }
    // Measured (32 directions): 0.11 at spacing 1; 0.006 at spacing 4, where
    // the footprints average the plate's neighbourhood and the chain reads
    // the texels nearest below it. The leak is there at spacing 1 and bounded.
    EXPECT_GT(leak[1], 0.05) << "the known leak at spacing 1";
    for (const auto& [spacing, l] : leak) EXPECT_LT(std::abs(l), 0.2) << "spacing " << spacing;
}

// A light or environment change re-projects the light only; switching
// between local and global visibility costs no update; a visibility
// parameter recomputes both caches; both are counted in the ledger, and
// hold only the resident (visible) bricks.
TEST_F(Sh, LightChangesReprojectOnlyAndCachesAreAccounted) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    streaming::MemoryBudget ledger;
    streaming::PoolOptions po;
    po.memory = &ledger;
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    auto fs = shFrame(*store, 24, 24);
    fs.params.sh.spacing = 2;
    fs.params.sh.global = true;
    illumination::Light sun;
    sun.vector = glm::normalize(glm::dvec3(0, -1, 0));
    fs.lights = {sun};
    const auto first = r.render(fs);
    EXPECT_GT(first.updateSeconds, 0);
    EXPECT_GT(first.cacheBytes, 0u);
    EXPECT_GE(ledger.peakByOwner().at("sh local cache") + ledger.peakByOwner().at("sh global cache"), first.cacheBytes);
    // 16 coefficients in 4 RGBA16 layers, (16/2 + 2)^3 texels per slot, two caches.
    const uint64_t perSlot = 2ull * 4 * 8 * 10 * 10 * 10;
    EXPECT_GE(first.cacheBytes, perSlot * first.bricksResident);
    EXPECT_LE(first.cacheBytes, perSlot * r.pool().pool().layout().capacity * 3 / 2);

    fs.lights[0].vector = glm::normalize(glm::dvec3(1, -0.2, 0));
    const auto turned = r.render(fs);
    EXPECT_EQ(turned.updateSeconds, 0) << "a light rotation re-projects the light only";
    EXPECT_NE(turned.rgba, first.rgba);
    fs.params.environment = testEnvironment(false);
    const auto lit = r.render(fs);
    EXPECT_EQ(lit.updateSeconds, 0) << "so does a new environment";
    EXPECT_NE(lit.rgba, turned.rgba);
    fs.params.sh.global = false;
    const auto local = r.render(fs);
    EXPECT_EQ(local.updateSeconds, 0) << "both visibilities are kept";
    EXPECT_NE(local.rgba, lit.rgba);
    fs.params.sh.bands = 2;
    const auto fewer = r.render(fs);
    EXPECT_GT(fewer.updateSeconds, 0) << "new bands recompute the visibility";
    EXPECT_LT(fewer.cacheBytes, first.cacheBytes);
}

}  // namespace
}  // namespace svi::test
