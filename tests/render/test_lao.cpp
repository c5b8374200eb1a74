// Local ambient occlusion against the independent reference: the cache per
// voxel (apron included) and the image, at matched parameters and against a
// converged A (many directions, fine steps); closed-form A in a homogeneous
// medium; the cache updated only when it must be, and counted in the ledger.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <optional>
#include <cstdio>
#include <glm/glm.hpp>

#include "cache_voxels.h"
#include "gpu_fixture.h"
#include "illumination/slot_cache.h"
#include "reference/model_reference.h"
#include "render/renderer.h"
#include "sparse/errors.h"
#include "sparse/slab_source.h"
#include "streaming/atlas_format.h"
#include "streaming/host_cache.h"
#include "streaming/memory_budget.h"

namespace svi::test {
namespace {

reference::AoModel modelOf(const illumination::AoParams& p) {
    return {p.radius, p.offset, p.step, p.directions, p.dirac, 1, p.far, p.farLevel};
}

class Lao : public GpuTest {
protected:
    // Every texel of every cache slot that a visible sample reads (lao
    // computes no others) against the reference A at the same point,
    // sampling the field the page table shows (the pool's level). With a
    // texel spacing above 1 the texels of the coarser grid a visible
    // sample's lattice cell holds, at the centre of their spacing^3 voxels.
    VoxelErrors cacheAgainst(render::Renderer& r, const reference::DenseLevels& dense,
                             const render::TransferFunction& tf, const reference::AoModel& model, uint32_t stride = 1,
                             bool midpoints = false, uint32_t spacing = 1) {
        const auto points = reference::controlPoints(tf);
        return cacheErrors(r, illumination::laoTechnique(), dense.info(), stride,
                           [&](const glm::dvec3& p, const std::array<int64_t, 3>& v, uint32_t level) {
                               const double j = midpoints ? 0.5 : reference::voxelJitter(v[0], v[1], v[2], level);
                               return reference::ambientOcclusion(dense, points, r.pool().level(), p, model, j);
                           },
                           true, spacing);
    }

    // A variant's image (`what`) against the reference's, which models the
    // variant too (bounded), and against the plain image `base` (printed:
    // what the variant costs is the scene's), which it must change.
    void variantImage(const std::vector<float>& image, const std::vector<float>& base, const render::FrameSettings& fs,
                      const reference::DenseLevels& dense, const render::TransferFunction& tf, const std::string& what,
                      const char* baseName) {
        const auto ref = reference::render(dense, reference::sceneOf(tf, fs, 0, reference::Integration::Segments));
        const auto re = reference::compare(image, ref);
        std::printf("[ figures ] lao image %s vs matched reference: %s\n", what.c_str(), re.describe().c_str());
        EXPECT_LE(re.worstRelativeRmse(), 1e-3) << what << ": " << re.describe();
        const auto ie = reference::compare(image, std::vector<double>(base.begin(), base.end()));
        std::printf("[ figures ] lao image %s vs %s: %s\n", what.c_str(), baseName, ie.describe().c_str());
        EXPECT_NE(image, base) << what;
    }

    render::FrameSettings laoFrame(const sparse::Store& store, uint32_t w, uint32_t h) {
        auto fs = framed(store, illumination::laoTechnique(), w, h);
        fs.params.keepCacheValues = true;
        fs.params.ao = {4, 0.5, 0.5, 16, false};
        return fs;
    }
};

// The cache equals the reference's A voxel for voxel at the same directions
// and segments (the spherical Fibonacci set of docs/rendering.md), for both
// forms; and the image equals the reference image with that A.
TEST_F(Lao, CacheAndImageMatchTheReference) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    for (bool dirac : {false, true}) {
        auto fs = laoFrame(*store, 64, 56);
        fs.params.ao.dirac = dirac;
        const auto frame = r.render(fs);
        EXPECT_GT(frame.updateSeconds, 0);
        EXPECT_EQ(frame.cacheBricks, frame.bricksResident);
        const auto e = cacheAgainst(r, dense, tf, modelOf(fs.params.ao));
        std::printf("[ figures ] lao %s cache vs matched reference: %llu voxels, rms %.3g, max %.3g\n",
                    dirac ? "dirac" : "volumetric", (unsigned long long)e.voxels, e.rms, e.max);
        EXPECT_GT(e.voxels, 10000u);
        // unorm16 rounding (7.6e-6) and 32-bit sums over 16 x 7 segments
        // (measured 1.4e-5).
        EXPECT_LT(e.max, 5e-5);
        const auto ref = reference::render(dense, reference::sceneOf(tf, fs, 0, reference::Integration::Segments));
        const auto ie = reference::compare(frame.rgba, ref);
        std::printf("[ figures ] lao %s image vs matched reference: %s\n", dirac ? "dirac" : "volumetric",
                    ie.describe().c_str());
        EXPECT_LE(ie.worstRelativeRmse(), 1e-3) << ie.describe();
        if (!(ie.worstRelativeRmse() <= 1e-3))
            ADD_FAILURE() << writeFailureImages(testName(), fs.width, fs.height, frame.rgba, ref);
    }
}

// --ao-spacing: a cache on a coarser texel grid holds, texel for texel, the
// reference's A at the centre of the texel's voxels (the same rays, a
// texel's jitter that of the voxel holding its centre), in about 1/s^3 of
// the bytes, and the image equals the reference's, which interpolates A on
// the same lattice. How far that image moves from the spacing-1 one is a
// property of the scene (thin shells alias on a coarse grid): printed, not
// bounded.
TEST_F(Lao, CoarserTexelGridsMatchTheReferenceAtTheirTexels) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = laoFrame(*store, 64, 56);
    const auto fine = r.render(fs);
    for (uint32_t spacing : {2u, 4u}) {
        fs.params.ao.spacing = spacing;
        const auto frame = r.render(fs);
        EXPECT_GT(frame.updateSeconds, 0);
        const double ratio = double(16 / spacing + 2) / 18;
        // The texels per slot shrink by ratio^3; the image's extent, on the
        // slot grid, rounds up (measured 1.08x and 1.2x of it).
        EXPECT_LE(double(frame.cacheBytes), 1.3 * double(fine.cacheBytes) * ratio * ratio * ratio);
        const auto e = cacheAgainst(r, dense, tf, modelOf(fs.params.ao), 1, false, spacing);
        const uint32_t edge = 16 / spacing + 2;
        std::printf("[ figures ] lao cache at spacing %u vs matched reference: %llu texels, rms %.3g, max %.3g\n", spacing,
                    (unsigned long long)e.voxels, e.rms, e.max);
        // The texels visible samples read, of all (the rest is transparent).
        const uint64_t all = uint64_t(frame.cacheBricks) * edge * edge * edge;
        std::printf("[ figures ] lao cache at spacing %u: %llu of %llu texels computed\n", spacing,
                    (unsigned long long)e.voxels, (unsigned long long)all);
        EXPECT_GT(e.voxels, all / 4);
        EXPECT_LT(e.voxels, all);
        EXPECT_LT(e.max, 5e-5);
        variantImage(frame.rgba, fine.rgba, fs, dense, tf, "at spacing " + std::to_string(spacing), "spacing 1");
    }
}

// --ao-far: beyond the far distance the rays sample a whole coarser level
// (the far field) in steps 2^L times longer. The cache equals the
// reference's A under that model texel for texel, and the image the
// reference's; the far field is counted in the ledger and in the cache's
// bytes; and the far zone changes A (what it costs against the all-fine A is
// a property of the scene: printed, not bounded).
TEST_F(Lao, FarZoneSamplesTheCoarserLevel) {
    auto store = sceneStore("phantom", 32, 8);  // levels 0 to 2
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    streaming::MemoryBudget ledger;
    streaming::PoolOptions po;
    po.memory = &ledger;
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    auto fs = laoFrame(*store, 64, 56);
    fs.params.ao.radius = 8;
    const auto fine = r.render(fs);
    for (uint32_t level : {1u, 2u}) {
        fs.params.ao.far = 3;
        fs.params.ao.farLevel = level;
        const auto frame = r.render(fs);
        EXPECT_GT(frame.updateSeconds, 0);
        const auto& d = store->info().levels[level].dims;
        EXPECT_GE(frame.cacheBytes, fine.cacheBytes + (d[0] + 1) * (d[1] + 1) * (d[2] + 1));
        EXPECT_GE(ledger.peakByOwner().at("lao far field"), frame.cacheBytes - fine.cacheBytes);
        const auto e = cacheAgainst(r, dense, tf, modelOf(fs.params.ao));
        std::printf("[ figures ] lao with far level %u vs matched reference: %llu voxels, rms %.3g, max %.3g\n", level,
                    (unsigned long long)e.voxels, e.rms, e.max);
        EXPECT_GT(e.voxels, 10000u);
        EXPECT_LT(e.max, 5e-5);
        variantImage(frame.rgba, fine.rgba, fs, dense, tf, "with far level " + std::to_string(level), "no far zone");
    }
    fs.params.ao.farLevel = 3;
    EXPECT_THROW(r.render(fs), InputError) << "the store has no level 3";
}

// In a streaming pool each brick takes its A from its own neighbourhood in
// the store (walkBricks, ao_update_dense), not from what the pool holds
// around it: under a budget that keeps coarser stand-ins beside level-0
// bricks, every slot equals the reference's A at its own level, and the
// walk's buffers are in the ledger within what the pool held back. (It reads
// the data as a resident pool would: a converged stream is the resident
// image bit for bit, Budget.StreamedEqualsResidentWhenTheBudgetHoldsIt.)
TEST_F(Lao, StreamingPoolWalksEachBricksNeighbourhood) {
    auto store = sceneStore("phantom", 64, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    const auto points = reference::controlPoints(tf);
    const auto fs = laoFrame(*store, 64, 56);
    // 3200 KiB: 56 of the 64 level-0 bricks, the rest of the volume from levels 1 and 2.
    streaming::MemoryBudget ledger(3200 << 10);
    streaming::PoolOptions po;
    po.memory = &ledger;
    po.stream = true;
    const uint64_t walk = illumination::laoTechnique().cacheFixedBytes(fs.params, store->info(), true);
    po.reserveBytes = walk + render::frameReserveBytes(fs.width, fs.height);  // as svi render holds them back
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    const auto img = r.renderConverged(fs, 16);
    EXPECT_TRUE(img.converged);
    std::map<uint32_t, int> levels;
    const auto& pool = r.pool().pool();
    for (uint32_t slot = 0; slot < pool.layout().capacity; ++slot)
        if (auto k = pool.keyOfSlot(slot)) levels[k->level]++;
    EXPECT_GT(levels[0], 0);
    EXPECT_LT(levels[0], 64) << "the budget keeps stand-ins";
    const auto e = cacheErrors(r, illumination::laoTechnique(), dense.info(), 1,
                               [&](const glm::dvec3& p, const std::array<int64_t, 3>& v, uint32_t level) {
                                   return reference::ambientOcclusion(dense, points, level, p, modelOf(fs.params.ao),
                                                                      reference::voxelJitter(v[0], v[1], v[2], level));
                               }, true);
    double walked = 0, computed = -1;
    for (const auto& [n, value] : img.cacheFigures) {
        if (n == "bricks_walked") walked = value;
        if (n == "bricks_computed") computed = value;
    }
    const auto peaks = ledger.peakByOwner();
    const uint64_t held = peaks.count("lao brick walk") ? peaks.at("lao brick walk") + peaks.at("brick walk") : 0;
    std::printf("[ figures ] lao in a streaming pool under 3200 KiB (%d level-0 slots of 64, %d coarser; %.0f computed "
                "from the store): cache vs the reference at each slot's level over %llu texels, max %.3g; the walk "
                "held %s\n",
                levels[0], int(pool.resident()) - levels[0], walked, (unsigned long long)e.voxels, e.max,
                sparse::formatBytes(held).c_str());
    EXPECT_GT(e.voxels, 100000u);
    EXPECT_LT(e.max, 5e-5);  // as resident (CacheAndImageMatchTheReference)
    EXPECT_GT(walked, 0);
    EXPECT_EQ(walked, computed) << "every slot from its neighbourhood in the store";
    EXPECT_GT(held, 0u);
    EXPECT_LE(held, walk);
    EXPECT_LE(ledger.peak(), ledger.limit());
}

// An update's batches take what the ledger has left, down to one slot: the
// same cache with half the staging a roomy ledger's update took left stays
// within the ledger and gives the same image.
TEST_F(Lao, UpdateBatchesFitWhatTheLedgerHasLeft) {
    auto store = sceneStore("phantom", 64, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    auto fs = laoFrame(*store, 32, 32);
    fs.params.keepCacheValues = false;
    // `leave`: the bytes the ledger has left for the update's staging once
    // the pool is built and the frame's and the cache's own are reserved
    // (a reservation takes the rest; the pool's host caches size themselves
    // by what is left, so it comes after them).
    uint64_t before = 0;  // the table, the frame buffers and the cache, from the roomy run
    auto renderIn = [&](streaming::MemoryBudget& ledger, std::optional<uint64_t> leave) {
        streaming::PoolOptions po;
        po.memory = &ledger;
        render::Renderer r(ctx());
        r.setVolume(*store, tf, po);
        std::optional<streaming::Reservation> squeeze;
        if (leave) {
            squeeze = ledger.reserve(ledger.available() - before - *leave, "squeeze");
            EXPECT_TRUE(squeeze.has_value());
        }
        const auto img = r.render(fs);
        EXPECT_EQ(r.pool().level(), 0u);
        return img.rgba;
    };
    streaming::MemoryBudget roomy;
    const auto image = renderIn(roomy, std::nullopt);
    const auto owners = roomy.peakByOwner();
    before = owners.at("transfer-function table") + owners.at("frame buffers") + owners.at("lao cache");
    const uint64_t staging = owners.at("lao cache update staging");
    streaming::MemoryBudget tight(roomy.peak() + staging);
    std::vector<float> got;
    try {
        got = renderIn(tight, staging / 2);
    } catch (const streaming::BudgetError& e) {
        FAIL() << "with half the staging left: " << e.what();
    }
    const uint64_t used = tight.peakByOwner().at("lao cache update staging");
    std::printf("[ figures ] lao update staging: %s in a roomy ledger, %s with %s left\n",
                sparse::formatBytes(staging).c_str(), sparse::formatBytes(used).c_str(),
                sparse::formatBytes(staging / 2).c_str());
    EXPECT_LE(used, staging / 2);
    EXPECT_LE(tight.peak(), tight.limit());
    EXPECT_EQ(got, image) << "batches of any size compute the same cache";
}

// The far field is in the ledger: its image while kept, its staging and
// source slab too while it is built (within what svi render holds back from
// the pool for it). Where the ledger cannot hold it, fit()
// refuses with a budget error that says to take a coarser level, and holds
// nothing; level 0 gives everything back.
// Lavapipe ends a shader invocation's loops after 65 535 iterations in all:
// an update pass of more directions times segments than that would leave
// the cache cut short without a word (1024 directions of 62 segments gave
// half the A of 256), so there it is refused naming --ao-directions; a
// device without the limit computes it.
TEST_F(Lao, PassesPastTheDriversLoopLimitAreRefused) {
    auto store = sceneStore("phantom", 16, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    auto fs = laoFrame(*store, 16, 16);
    fs.params.ao.radius = 16;
    fs.params.ao.step = 0.25;
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    fs.params.ao.directions = 256;  // 2 x 256 x 64 + 64 iterations: within the limit
    EXPECT_NO_THROW(r.render(fs));
    fs.params.ao.directions = 1024;
    if (ctx().loopLimit()) {
        try {
            r.render(fs);
            ADD_FAILURE() << "1024 directions of 62 segments rendered past the loop limit";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("--ao-directions"), std::string::npos) << e.what();
        }
    } else {
        EXPECT_NO_THROW(r.render(fs));
    }
}

TEST_F(Lao, FarFieldIsHeldInTheLedger) {
    auto store = sceneStore("phantom", 32, 8);
    illumination::VolumeOnDevice v;
    v.ctx = &ctx();
    v.store = store.get();
    streaming::MemoryBudget roomy;
    v.memory = &roomy;
    illumination::FarField far;
    far.fit(v, 1);
    ASSERT_TRUE(far.active());
    const uint64_t codes = 17 * 17 * 17 * streaming::chooseEncoding(store->info()).bytesPerVoxel();  // level 1: 16^3, + 1
    EXPECT_GE(far.bytes(), codes);
    EXPECT_EQ(roomy.byOwner().at("lao far field"), far.bytes()) << "the image alone once built";
    EXPECT_GE(roomy.peakByOwner().at("lao far field"), far.bytes() + codes) << "and its staging while built";
    // What svi render holds back from the pool for it covers that peak.
    illumination::TechniqueParams tp;
    tp.ao.far = 2;
    tp.ao.farLevel = 1;
    EXPECT_GE(illumination::laoTechnique().cacheFixedBytes(tp, store->info(), false), roomy.peakByOwner().at("lao far field"));

    streaming::MemoryBudget tight(far.bytes() / 2);
    v.memory = &tight;
    illumination::FarField refused;
    try {
        refused.fit(v, 1);
        ADD_FAILURE() << "half the image's bytes cannot hold it";
    } catch (const streaming::BudgetError& e) {
        EXPECT_NE(std::string(e.what()).find("coarser --ao-far-level"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(refused.active());
    EXPECT_EQ(tight.used(), 0u);

    far.fit(v, 0);
    EXPECT_FALSE(far.active());
    EXPECT_EQ(far.bytes(), 0u);
    EXPECT_EQ(roomy.used(), 0u);
}

// With lights, lao adds phong's gradient terms to La A (as in the papers):
// the image against the reference's, which sums the same Blinn-Phong terms
// from its own gradients, with a directional and a point light; the light
// changes the image but not the cache (A takes no light).
TEST_F(Lao, GradientLightsMatchTheReference) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = laoFrame(*store, 64, 56);
    const auto unlit = r.render(fs);
    EXPECT_GT(unlit.updateSeconds, 0);
    fs.lights = {illumination::parseLight("dir:-0.3,-1,-0.5:0.8"), illumination::parseLight("point:40,40,60:0.6")};
    const auto lit = r.render(fs);
    EXPECT_EQ(lit.updateSeconds, 0) << "a light does not touch A";
    const auto ref = reference::render(dense, reference::sceneOf(tf, fs, 0, reference::Integration::Segments));
    const auto e = reference::compare(lit.rgba, ref);
    std::printf("[ figures ] lao with a directional and a point light, image vs matched reference: %s\n",
                e.describe().c_str());
    // The same discretisation on both sides (measured 2.5e-6).
    EXPECT_LE(e.worstRelativeRmse(), 1e-3) << e.describe();
    if (!(e.worstRelativeRmse() <= 1e-3)) ADD_FAILURE() << writeFailureImages(testName(), fs.width, fs.height, lit.rgba, ref);
    // The lights add light: the lit image is brighter than the unlit one by
    // far more than that error.
    double sumLit = 0, sumUnlit = 0;
    for (size_t i = 0; i < lit.rgba.size(); i += 4) sumLit += lit.rgba[i], sumUnlit += unlit.rgba[i];
    EXPECT_GT(sumLit, 1.2 * sumUnlit);
}

// The schedule of a progressive cache: 4x the directions in each frame,
// from a quarter of them or fewer, ending at N.
TEST(ProgressiveDirections, FourTimesMoreInEachFrameEndingAtTheCount) {
    using V = std::vector<uint32_t>;
    EXPECT_EQ(illumination::progressiveDirections(3), V({3}));
    EXPECT_EQ(illumination::progressiveDirections(4), V({1, 4}));
    EXPECT_EQ(illumination::progressiveDirections(16), V({4, 16}));
    EXPECT_EQ(illumination::progressiveDirections(48), V({12, 48}));
    EXPECT_EQ(illumination::progressiveDirections(64), V({4, 16, 64}));
    EXPECT_EQ(illumination::progressiveDirections(4096), V({4, 16, 64, 256, 1024, 4096}));
}

// --ao-progressive: a whole new cache comes first from a quarter of the
// directions or fewer (their own spherical Fibonacci set), and each frame
// after refines it with 4x as many: 16 directions take two frames (4, 16),
// 64 three (4, 16, 64). Each cache is the reference's A at its count, the
// last image a plain render's bit for bit; a converging render takes those
// frames and stops.
TEST_F(Lao, ProgressiveCacheRefinesOverFrames) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    // The schedules as they must be (not read from the code under test).
    for (const auto& counts : {std::vector<uint32_t>{4, 16}, std::vector<uint32_t>{4, 16, 64}}) {
        const uint32_t n = counts.back();
        SCOPED_TRACE(std::to_string(n) + " directions");
        render::Renderer r(ctx()), plain(ctx());
        r.setVolume(*store, tf);
        plain.setVolume(*store, tf);
        auto fs = laoFrame(*store, 48, 40);
        fs.params.ao.directions = n;
        const auto full = plain.render(fs);
        fs.params.ao.progressive = true;
        std::vector<std::vector<float>> images;
        for (uint32_t directions : counts) {
            const auto f = r.render(fs);
            EXPECT_EQ(f.cacheRefining, directions < n) << directions;
            EXPECT_EQ(f.converged, directions == n) << directions << ": a frame on a coarse cache is not final";
            EXPECT_GT(f.updateSeconds, 0) << directions;
            auto model = modelOf(fs.params.ao);
            model.directions = directions;
            const auto e = cacheAgainst(r, dense, tf, model);
            std::printf("[ figures ] lao progressive to %u directions, step of %u: update %.3f s, max %.3g from the "
                        "reference's\n",
                        n, directions, f.updateSeconds, e.max);
            EXPECT_LT(e.max, 5e-5) << directions;
            if (!images.empty()) {
                EXPECT_NE(f.rgba, images.back()) << directions;
            }
            images.push_back(f.rgba);
        }
        EXPECT_NE(images.front(), full.rgba);
        EXPECT_EQ(images.back(), full.rgba) << "refined equals a plain render";
        EXPECT_EQ(r.render(fs).updateSeconds, 0) << "refined, then final";
        render::Renderer converging(ctx());
        converging.setVolume(*store, tf);
        const auto c = converging.renderConverged(fs, 8);
        EXPECT_TRUE(c.converged);
        EXPECT_EQ(c.frames, counts.size());
        EXPECT_EQ(c.rgba, full.rgba);
    }
}


// Against a converged A (256 directions, midpoints of Δref/8 segments; on
// every 23rd voxel, for time) the cache's error is the cost of its direction
// count and step (with per-voxel offsets the step's share is noise, not
// rings); more directions and a finer step cut it.
TEST_F(Lao, MoreDirectionsAndFinerStepsApproachTheIntegral) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    const reference::DenseLevels dense(*store);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    const reference::AoModel converged{4, 0.5, 0.125, 256, false};
    double previous = 1e300;
    for (auto [n, step] : {std::pair{8u, 0.5}, std::pair{32u, 0.125}}) {
        auto fs = laoFrame(*store, 8, 8);
        fs.params.ao.directions = n;
        fs.params.ao.step = step;
        r.render(fs);
        const auto e = cacheAgainst(r, dense, tf, converged, 23, true);
        std::printf("[ figures ] lao cache, %u directions, step %g, vs 256 directions, step 1/8: rms %.3g, max %.3g\n",
                    n, step, e.rms, e.max);
        EXPECT_LT(e.rms, previous / 2);
        previous = e.rms;
    }
    EXPECT_LT(previous, 0.004);
}

// In a homogeneous medium far from the border A has a closed form:
// volumetric (1 − e^(−σL)) / (σL), Dirac e^(−σL), with L = R − a.
TEST_F(Lao, HomogeneousMediumHasTheClosedForm) {
    auto store = homogeneousStore(24, 0.5);
    const double alpha = 0.1;
    render::TransferFunction tf({{0, {1, 1, 1, alpha}}, {2, {1, 1, 1, alpha}}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    const double sigmaL = -std::log(1 - alpha) * (4 - 0.5);  // σt = −ln(1 − α)/Δref, L = 3.5 Δref
    for (bool dirac : {false, true}) {
        auto fs = laoFrame(*store, 8, 8);
        fs.params.ao.dirac = dirac;
        r.render(fs);
        // Voxel (11, 11, 11): brick (0, 0, 0), slot voxel 12 (the apron is 0).
        const auto& pool = r.pool().pool();
        const auto slot = pool.slotOf({0, 0, 0, 0});
        ASSERT_TRUE(slot);
        const auto values = r.cache(illumination::laoTechnique())->values(*slot);
        const uint32_t edge = pool.layout().slotEdge;
        ASSERT_EQ(values.size(), size_t(edge) * edge * edge);
        const double got = values[12 + edge * (12 + size_t(edge) * 12)];
        const double want = dirac ? std::exp(-sigmaL) : (1 - std::exp(-sigmaL)) / sigmaL;
        std::printf("[ figures ] lao %s in a homogeneous medium: %.6f, closed form %.6f\n", dirac ? "dirac" : "volumetric",
                    got, want);
        EXPECT_NEAR(got, want, 2e-5);
    }
}

// The cache is computed once per volume and parameter set, counted in the
// ledger, and recomputed when a parameter changes.
TEST_F(Lao, UpdatesOnlyWhenStaleAndIsAccounted) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    streaming::MemoryBudget ledger;
    streaming::PoolOptions po;
    po.memory = &ledger;
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    auto fs = laoFrame(*store, 16, 16);
    const auto first = r.render(fs);
    EXPECT_GT(first.updateSeconds, 0);
    EXPECT_GT(first.cacheBytes, 0u);
    EXPECT_GE(ledger.peakByOwner().at("lao cache"), first.cacheBytes);
    const auto again = r.render(fs);
    EXPECT_EQ(again.updateSeconds, 0) << "nothing changed, nothing recomputed";
    EXPECT_EQ(again.rgba, first.rgba);
    fs.params.ao.radius = 2;
    const auto changed = r.render(fs);
    EXPECT_GT(changed.updateSeconds, 0) << "a new radius recomputes the cache";
    EXPECT_NE(changed.rgba, first.rgba);
}

}  // namespace
}  // namespace svi::test
