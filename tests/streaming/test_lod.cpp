// Level-of-detail selection (issue 4, Ljung et al. 2006 flat blocking):
// budget and footprint behaviour of selectLod, transparent bricks never
// loaded, and no seams where neighbouring bricks come from different levels.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <glm/glm.hpp>

#include "gpu_fixture.h"
#include "reference/model_reference.h"
#include "render/image_compare.h"
#include "render/renderer.h"
#include "sparse/errors.h"
#include "shaders/shared/frame_params.h"
#include "streaming/brick_assembler.h"
#include "streaming/host_cache.h"
#include "streaming/lod.h"

namespace svi::test {
namespace {

using streaming::BrickPool;

streaming::LodRequest request(const render::TransferFunction& tf, uint64_t slots) {
    streaming::LodRequest rq;
    rq.slots = slots;
    rq.tf = [tf](double v) {
        auto c = tf.evaluate(v);
        return std::array<double, 4>{c.r, c.g, c.b, c.a};
    };
    rq.maxOpacity = [tf](double lo, double hi) { return tf.maxOpacity(lo, hi); };
    return rq;
}

class Lod : public GpuTest {};

TEST_F(Lod, SelectionFitsTheSlotsAndRefinesNearTheEyeFirst) {
    auto store = sceneStore("phantom", 128, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    auto full = streaming::selectLod(*store, request(tf, UINT64_MAX));
    ASSERT_FALSE(full.limitedByBudget);
    EXPECT_EQ(full.bricksPerLevel[0], full.bricks.size()) << "unlimited: the finest level everywhere";
    EXPECT_EQ(full.bricks.size(), full.visibleFinest);
    auto g = render::geometryOf(store->info());
    const glm::dvec3 centre = 0.5 * (g.boxMin + g.boxMax);
    auto viewFrom = [&](glm::dvec3 eye) {
        streaming::LodView v;
        v.eye = {eye.x, eye.y, eye.z};
        const glm::dvec3 f = glm::normalize(centre - eye);
        v.forward = {f.x, f.y, f.z};
        v.halfDiagonalRadians = std::atan(std::tan(15 * M_PI / 180) * std::sqrt(2.0));
        v.pixelsPerRadian = 256 / (30 * M_PI / 180);
        v.imagePixels = 256 * 256;
        return v;
    };
    // Opposite corners, far enough that the whole volume is in view and
    // bricks' footprints differ with distance.
    const glm::dvec3 eyeA = g.boxMin - 150.0, eyeB = g.boxMax + 150.0;
    uint64_t lastFine = 0;
    for (uint64_t slots : {8ull, 40ull, 150ull, 400ull}) {
        auto rq = request(tf, slots);
        rq.view = viewFrom(eyeA);
        auto a = streaming::selectLod(*store, rq);
        rq.view = viewFrom(eyeB);
        auto b = streaming::selectLod(*store, rq);
        EXPECT_LE(a.bricks.size(), slots) << "never more bricks than slots";
        EXPECT_TRUE(a.limitedByBudget) << slots;
        EXPECT_GE(a.regionsPerLevel[0], lastFine) << "more slots never mean fewer fine regions";
        lastFine = a.regionsPerLevel[0];
        // The fine bricks chosen for eye A lie nearer A than those chosen for B.
        auto meanDistance = [&](const streaming::LodSelection& sel, glm::dvec3 eye) {
            double d = 0, n = 0;
            for (const auto& k : sel.bricks) {
                if (k.level != 0) continue;
                d += glm::length(glm::dvec3((k.x + 0.5) * 16, (k.y + 0.5) * 16, (k.z + 0.5) * 16) - eye);
                n += 1;
            }
            return n > 0 ? d / n : 0.0;
        };
        if (a.regionsPerLevel[0] && b.regionsPerLevel[0]) {
            EXPECT_LT(meanDistance(a, eyeA), meanDistance(b, eyeA)) << slots << " slots";
        }
    }
}

// Bricks whose neighbourhood the transfer function makes transparent are
// never selected, so never loaded.
TEST_F(Lod, TransparentBricksAreNeverLoaded) {
    auto store = sceneStore("cloud", 96, 16);
    const auto range = store->info().valueRange;
    const double cut = range[0] + 0.3 * (range[1] - range[0]);
    render::TransferFunction tf({{cut - 1e-3 * (range[1] - range[0]), {1, 1, 1, 0}}, {cut, {1, 0.8, 0.6, 0.3}}, {range[1], {1, 1, 1, 0.6}}});
    streaming::PoolOptions po;
    po.stream = true;
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    render::FrameSettings fs;
    fs.width = fs.height = 64;
    auto g = render::geometryOf(store->info());
    fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
    auto f = r.renderConverged(fs, 16);
    ASSERT_TRUE(f.converged);
    std::printf("[ figures ] transparent below %.3g: %zu bricks selected, %u resident\n", cut,
                r.pool().selection().bricks.size(), r.pool().pool().resident());
    const auto& pool = r.pool().pool();
    const uint32_t top = uint32_t(store->info().levels.size() - 1);
    uint32_t checked = 0;
    for (uint32_t s = 0; s < pool.layout().capacity; ++s) {
        auto k = pool.keyOfSlot(s);
        if (!k || k->level == top) continue;
        auto nr = streaming::neighbourhoodRange(*store, *k);
        EXPECT_GT(tf.maxOpacity(nr[0], nr[1]), 0) << "brick " << k->level << "/" << k->x << "," << k->y << "," << k->z;
        ++checked;
    }
    EXPECT_GT(checked, 0u);
    const auto& sel = r.pool().selection();
    // (A brick is visible when its neighbourhood is: unstored bricks next to
    // visible ones count, so compare with all level-0 bricks.)
    EXPECT_LT(sel.visibleFinest, store->info().levels[0].totalBricks) << "the transfer function hides some bricks";
    EXPECT_LT(r.pool().pool().resident(), store->info().levels[0].totalBricks);
    bool drawn = false;
    for (size_t i = 3; i < f.rgba.size(); i += 4) drawn |= f.rgba[i] > 0;
    EXPECT_TRUE(drawn) << "and shows the rest";
}

// Seams. With a budget that mixes levels 0 to 3, the field the ray caster
// samples (Renderer::probe runs the shader's sampleVolume) is continuous
// across every face between bricks rendered from different levels, where
// each side's own level would jump; and everywhere it equals a CPU mirror of
// the blending rule on the dense levels (so the blend is what it claims).
TEST_F(Lod, SampledFieldIsContinuousAcrossLevels) {
    auto store = sceneStore("marschner-lobb", 128, 16);
    const auto& info = store->info();
    const uint32_t B = info.brickSize;
    const double range = info.valueRange[1] - info.valueRange[0];
    auto tf = render::TransferFunction::preset("ct-soft", info.valueRange);
    streaming::MemoryBudget ledger;
    streaming::PoolOptions po;
    po.stream = true;
    po.memory = &ledger;
    po.budgetBytes = 110 * 2 * 5832;  // 110 slots of 18^3 u16: a fifth of the 512 level-0 bricks
    po.maxLoadsPerFrame = 12;
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    render::FrameSettings fs;
    fs.width = fs.height = 64;
    auto g = render::geometryOf(info);
    fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
    fs.camera.eye = g.boxMin - 20.0;  // near one corner: levels fall off with distance

    // Resident level per visible level-0 brick (-1: not sampled).
    const auto& page = r.pool().pool().pageTable();
    const auto pd = r.pool().pool().pageDims();
    auto levelAt = [&](uint32_t x, uint32_t y, uint32_t z) -> int {
        const uint32_t e = page[x + pd[0] * (y + pd[1] * z)];
        if (!(e & gpu::kPageVisibleBit) || !(e & gpu::kPageSlotMask)) return -1;
        return int((e >> gpu::kPageLevelShift) & gpu::kPageLevelMask);
    };
    const reference::DenseLevels dense(*store);

    // The blending rule, mirrored: the last level-0 voxel before a +face
    // blends towards the neighbours' levels.
    auto mirror = [&](glm::dvec3 p) {
        for (int a = 0; a < 3; ++a) p[a] = std::clamp(p[a], 0.0, double(info.dims[a]) - 1);
        uint32_t b0[3];
        for (int a = 0; a < 3; ++a) b0[a] = std::min(uint32_t(p[a]) / B, pd[a] - 1);
        const int own = levelAt(b0[0], b0[1], b0[2]);
        const double v = dense.field(uint32_t(own), p);
        double w[3];
        for (int a = 0; a < 3; ++a) {
            const double r0 = p[a] - double(b0[a] * B) - (B - 1);
            w[a] = r0 > 0 && b0[a] + 1 < pd[a] ? r0 : 0;
        }
        double sum = 0, wsum = (1 - w[0]) * (1 - w[1]) * (1 - w[2]);
        for (int c = 1; c < 8; ++c) {
            double wc = 1;
            uint32_t bn[3];
            bool skip = false;
            for (int a = 0; a < 3; ++a) {
                const int d = (c >> a) & 1;
                if (d && w[a] == 0) skip = true;
                bn[a] = b0[a] + uint32_t(d);
                wc *= d ? w[a] : 1 - w[a];
            }
            if (skip) continue;
            const int ln = levelAt(bn[0], bn[1], bn[2]);
            if (ln < 0) continue;
            wsum += wc;
            if (ln != own) sum += wc * (dense.field(uint32_t(ln), p) - v);
        }
        return v + sum / wsum;
    };

    // While the stream refines, after every frame's loads and evictions (page
    // entries changed: finer bricks arrived where coarser ones stood in), the
    // sampled field follows the table as it is then. First the far corner's view, then the near one's, a few bricks
    // a frame.
    const double tol = r.pool().encoding().scale + 1e-5 * range;
    std::mt19937 frameRng(11);
    std::uniform_real_distribution<double> frameU(0.0, 127.0);
    int frames = 0, frameBad = 0;
    uint64_t loaded = 0, evicted = 0;
    auto checkEachFrame = [&](const render::FrameResult& f) {
        ++frames;
        loaded += f.feedback.loaded;
        evicted += f.feedback.evicted;
        std::vector<glm::vec3> q(500);
        for (auto& p : q) p = glm::vec3(frameU(frameRng), frameU(frameRng), frameU(frameRng));
        const auto got = r.probe(q);
        for (size_t i = 0; i < q.size(); ++i)
            if (!std::isnan(got[i]) && std::abs(got[i] - mirror(glm::dvec3(q[i]))) > tol) ++frameBad;
    };
    render::FrameSettings far = fs;
    far.camera.eye = g.boxMax + 20.0;
    ASSERT_TRUE(r.renderConverged(far, 64, checkEachFrame).converged);
    ASSERT_TRUE(r.renderConverged(fs, 64, checkEachFrame).converged);
    std::printf("[ figures ] %d frames, %llu bricks loaded, %llu evicted, the field checked at 500 points after each\n",
                frames, (unsigned long long)loaded, (unsigned long long)evicted);
    EXPECT_GT(frames, 4) << "loads spread over frames";
    EXPECT_GT(loaded, 20u) << "entries changed over the frames";
    EXPECT_EQ(frameBad, 0) << "the sampled field left the page table's rule while entries changed";

    // Faces between visible bricks of different resident levels, by pair.
    std::map<std::pair<int, int>, int> pairs;
    std::vector<glm::vec3> pts;
    std::vector<double> ownJump;  // what each side's own level would leave at the face
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const double eps = 1e-3;
    for (uint32_t z = 0; z < pd[2]; ++z)
        for (uint32_t y = 0; y < pd[1]; ++y)
            for (uint32_t x = 0; x < pd[0]; ++x)
                for (int a = 0; a < 3; ++a) {
                    uint32_t n[3] = {x, y, z};
                    if (++n[a] >= pd[a]) continue;
                    const int la = levelAt(x, y, z), lb = levelAt(n[0], n[1], n[2]);
                    if (la < 0 || lb < 0 || la == lb) continue;
                    pairs[{std::min(la, lb), std::max(la, lb)}]++;
                    for (int k = 0; k < 6; ++k) {
                        glm::dvec3 q(x * B + u01(rng) * B, y * B + u01(rng) * B, z * B + u01(rng) * B);
                        q[a] = double(n[a] * B);
                        glm::dvec3 lo = q, hi = q;
                        lo[a] -= eps;
                        hi[a] += eps;
                        pts.push_back(glm::vec3(lo));
                        pts.push_back(glm::vec3(hi));
                        ownJump.push_back(std::abs(dense.field(uint32_t(la), lo) - dense.field(uint32_t(lb), hi)));
                    }
                }
    for (const auto& [pr, count] : pairs)
        std::printf("[ figures ] faces between levels %d and %d: %d\n", pr.first, pr.second, count);
    ASSERT_TRUE(pairs.count({0, 1})) << "the budget mixes levels 0 and 1";
    bool coarsePair = false;  // a face between voxel centres on both sides
    for (const auto& [pr, count] : pairs) coarsePair |= pr.first >= 1;
    ASSERT_TRUE(coarsePair) << "and levels above 0 with each other";

    const auto probed = r.probe(pts);
    double worstJump = 0, worstOwn = 0;
    for (size_t i = 0; i < ownJump.size(); ++i) {
        ASSERT_FALSE(std::isnan(probed[2 * i]) || std::isnan(probed[2 * i + 1]));
        worstJump = std::max(worstJump, std::abs(double(probed[2 * i + 1]) - double(probed[2 * i])));
        worstOwn = std::max(worstOwn, ownJump[i]);
    }
    std::printf("[ figures ] %zu points across level borders: largest jump of the sampled field %.3g, of the sides' own "
                "levels %.3g (data range %.3g)\n", ownJump.size(), worstJump, worstOwn, range);
    EXPECT_GT(worstOwn, 0.05 * range) << "the levels differ at these faces: a plain lookup would show seams";
    // Across 2 eps the blended field moves by at most its slope times 2 eps:
    // the transition is one level-0 voxel wide, so that slope is at most the
    // levels' difference there per voxel plus the field's own (the largest
    // step between neighbouring voxels of level 0). A seam jumps by a good
    // part of worstOwn instead.
    double slope = 0;
    for (int64_t z = 0; z < int64_t(info.dims[2]); ++z)
        for (int64_t y = 0; y < int64_t(info.dims[1]); ++y)
            for (int64_t x = 0; x < int64_t(info.dims[0]); ++x) {
                const double v = dense.at(0, x, y, z);
                slope = std::max({slope, std::abs(dense.at(0, x + 1, y, z) - v), std::abs(dense.at(0, x, y + 1, z) - v),
                                  std::abs(dense.at(0, x, y, z + 1) - v)});
            }
    std::printf("[ figures ] bound on the jump: 2 eps (%.3g + %.3g per voxel) = %.3g\n", worstOwn, slope,
                2 * eps * (worstOwn + slope));
    EXPECT_LT(worstJump, 2 * eps * (worstOwn + slope));

    // The sampled field equals the mirror at random points (zones included)
    // to within the atlas quantisation.
    std::vector<glm::vec3> rnd;
    for (int i = 0; i < 4000; ++i) {
        glm::dvec3 q(u01(rng) * 127, u01(rng) * 127, u01(rng) * 127);
        // Half of them in a transition slab.
        if (i % 2) q[i % 3] = std::floor(q[i % 3] / B) * B + B - 1 + u01(rng);
        rnd.push_back(glm::vec3(q));
    }
    const auto got = r.probe(rnd);
    int bad = 0, sampled = 0;
    double worst = 0;
    for (size_t i = 0; i < rnd.size(); ++i) {
        if (std::isnan(got[i])) continue;
        ++sampled;
        const double want = mirror(glm::dvec3(rnd[i]));
        worst = std::max(worst, std::abs(got[i] - want));
        if (std::abs(got[i] - want) > tol) ++bad;
    }
    std::printf("[ figures ] probe vs CPU mirror: %d points sampled, largest difference %.3g (quantum %.3g)\n", sampled,
                worst, r.pool().encoding().scale);
    EXPECT_GT(sampled, 1000);
    EXPECT_EQ(bad, 0);
}

// On the device: a budget too small for level 0 everywhere mixes levels; the
// image is closer to the level-0 reference than the all-level-1 image is.
// (That no seam adds to the error is shown on the sampled field itself, by
// SampledFieldIsContinuousAcrossLevels: an image's RMSE barely sees a seam.)
TEST_F(Lod, MixedLevelsAreCloserToTheReferenceThanTheCoarseLevel) {
    auto store = sceneStore("marschner-lobb", 64, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    render::FrameSettings fs;
    fs.width = fs.height = 80;
    fs.technique = &illumination::eaTechnique();
    auto g = render::geometryOf(store->info());
    fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
    const auto ref = reference::render(reference::DenseLevels(*store),
                                       reference::sceneOf(tf, fs, 0, reference::Integration::Segments));

    streaming::PoolOptions coarseOpts;
    coarseOpts.level = 1;
    render::Renderer coarse(ctx());
    coarse.setVolume(*store, tf, coarseOpts);
    auto ec = reference::compare(coarse.render(fs).rgba, ref);

    streaming::MemoryBudget ledger;
    streaming::PoolOptions po;
    po.stream = true;
    po.memory = &ledger;
    po.budgetBytes = 36 * 5832;  // 36 slots of 18^3 u8: ~half of the 64 level-0 bricks
    render::Renderer mixed(ctx());
    mixed.setVolume(*store, tf, po);
    auto f = mixed.renderConverged(fs, 16);
    ASSERT_TRUE(f.converged);
    const auto& sel = mixed.pool().selection();
    ASSERT_GT(sel.regionsPerLevel[0], 0u);
    ASSERT_GT(sel.regionsPerLevel[1], 0u) << "the budget forces a mix of levels";
    auto em = reference::compare(f.rgba, ref);
    std::printf("[ figures ] vs level-0 reference: all level 1 RMSE %.3g, mixed (%llu/%llu regions at 0/1) RMSE %.3g\n",
                ec.worstRelativeRmse(), (unsigned long long)sel.regionsPerLevel[0], (unsigned long long)sel.regionsPerLevel[1],
                em.worstRelativeRmse());
    EXPECT_LT(em.worstRelativeRmse(), ec.worstRelativeRmse());
    if (!(em.worstRelativeRmse() < ec.worstRelativeRmse()))
        ADD_FAILURE() << writeFailureImages("Lod.Mixed", fs.width, fs.height, f.rgba, ref);
}

// --lod-tolerance: a resident pool holds the cut for the view that leaves
// unrefined only what the histograms and footprints predict the image does
// not need; its image stays close to the full level's with fewer bricks.
TEST_F(Lod, ToleranceLeavesCoarseWhatTheImageDoesNotNeed) {
    auto store = sceneStore("phantom", 128, 16);
    const auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    size_t lastBricks = SIZE_MAX;
    for (double tol : {0.0, 0.01, 0.2, 1.0}) {
        auto rq = request(tf, UINT64_MAX);
        rq.tolerance = tol;
        const auto sel = streaming::selectLod(*store, rq);
        EXPECT_LE(sel.bricks.size(), lastBricks) << "a larger tolerance never selects more bricks";
        lastBricks = sel.bricks.size();
        if (tol == 0) EXPECT_EQ(sel.bricksPerLevel[0], sel.bricks.size()) << "0: the finest level everywhere";
        else EXPECT_LE(sel.remainingGain, tol * sel.topGain * (1 + 1e-9)) << tol;
    }
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto fs = framed(*store, illumination::phongTechnique(), 96, 96);
    const auto full = r.render(fs);
    fs.lodTolerance = 0.05;
    const auto cut = r.render(fs);
    const double e = render::relativeRmse(cut.rgba, full.rgba);
    std::printf("[ figures ] lod tolerance 0.05: %llu of %llu bricks resident, relative RMSE %.4f to the full level\n",
                (unsigned long long)cut.bricksResident, (unsigned long long)full.bricksResident, e);
    EXPECT_LT(cut.bricksResident, 0.8 * double(full.bricksResident));
    EXPECT_LT(e, 0.02);
    EXPECT_GT(r.pool().selection().regionsPerLevel[1], 0u) << "some regions from level 1";
    // Built with the cut from the start (svi render, svi bench): the same bricks, the same image.
    streaming::PoolOptions po;
    po.lodTolerance = 0.05;
    po.lodView = render::lodViewOf(fs);
    render::Renderer direct(ctx());
    direct.setVolume(*store, tf, po);
    const auto once = direct.render(fs);
    EXPECT_EQ(once.bricksResident, cut.bricksResident);
    EXPECT_EQ(render::relativeRmse(once.rgba, cut.rgba), 0);
    fs.lodTolerance = 0;
    EXPECT_EQ(render::relativeRmse(r.render(fs).rgba, full.rgba), 0) << "tolerance 0 loads the full level again";
    fs.lodTolerance = 1.5;
    EXPECT_THROW(r.render(fs), InputError);
}

// A resident pool whose every brick is of a coarser level than the pool's
// (the cut at tolerance 1: the top level everywhere) has no blend bits, but
// phong's gradient stencil reads shifted cells as the pool's level's
// neighbours only in the pipeline without the blend code: the renderer
// takes the blend variant wherever a slot of another level is mapped
// (BrickPool::mapsOtherLevels). The frame is the model's: the top level's
// field, the gradient over one voxel of the pool's level (docs/rendering.md,
// "phong"), to the reference agreement's bound.
TEST_F(Lod, ACutOfAnotherLevelEverywhereShadesAsTheModelSays) {
    auto store = sceneStore("phantom", 64, 16);
    const auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    auto fs = framed(*store, illumination::phongTechnique(), 80, 72);
    fs.lodTolerance = 1;
    streaming::PoolOptions po;
    po.lodTolerance = 1;
    po.lodView = render::lodViewOf(fs);
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    const auto frame = r.render(fs);
    const uint32_t top = uint32_t(store->info().levels.size() - 1);
    ASSERT_GT(top, 0u);
    ASSERT_EQ(frame.level, 0u);
    ASSERT_EQ(r.pool().pool().blendEntries(), 0u) << "one level everywhere";
    ASSERT_EQ(r.pool().selection().bricksPerLevel[top], r.pool().selection().bricks.size()) << "the top level's cut";
    ASSERT_TRUE(r.pool().pool().mapsOtherLevels(0));
    const reference::DenseLevels dense(*store);
    auto scene = reference::sceneOf(tf, fs, top, reference::Integration::Segments);
    scene.gradientLevel = 0;
    const auto ref = reference::render(dense, scene);
    const auto e = reference::compare(frame.rgba, ref);
    std::printf("[ figures ] phong, the top level's cut in a level-0 pool: %s\n", e.describe().c_str());
    EXPECT_LE(e.worstRelativeRmse(), 1e-3) << e.describe();
    if (!(e.worstRelativeRmse() <= 1e-3)) ADD_FAILURE() << writeFailureImages(testName(), fs.width, fs.height, frame.rgba, ref);
}

}  // namespace
}  // namespace svi::test
