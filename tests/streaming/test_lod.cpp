// Level-of-detail selection (issue 4, Ljung et al. 2006 flat blocking):
// budget and footprint behaviour of selectLod, transparent bricks never
// loaded, and no seams where neighbouring bricks come from different levels.
#include <gtest/gtest.h>

#include <cmath>
#include <glm/glm.hpp>

#include "gpu_fixture.h"
#include "reference_renderer.h"
#include "render/renderer.h"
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
    render::PoolOptions po;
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

// Seams: a level-0 brick next to a region selected at level 1 has its apron
// filled from level 1, interpolated at the apron voxels' positions: at the
// shared border the fine brick's samples equal the coarse field (dense
// level-1 reference, read brick by brick from the store).
TEST_F(Lod, FineApronFollowsTheCoarserNeighbour) {
    auto store = sceneStore("marschner-lobb", 64, 16);
    const auto& info = store->info();
    const int B = 16, E = 18;
    // Level 1, dense.
    const auto& l1 = info.levels[1];
    std::vector<double> dense1(l1.dims[0] * l1.dims[1] * l1.dims[2]);
    std::vector<std::byte> buf(info.brickBytes());
    for (uint32_t z = 0; z < l1.bricks[2]; ++z)
        for (uint32_t y = 0; y < l1.bricks[1]; ++y)
            for (uint32_t x = 0; x < l1.bricks[0]; ++x) {
                store->read({1, x, y, z}, buf);
                std::vector<float> v(size_t(B) * B * B);
                streaming::decodeVoxels(info.type, buf, v);
                for (int k = 0; k < B; ++k)
                    for (int j = 0; j < B; ++j)
                        for (int i = 0; i < B; ++i) {
                            uint64_t gx = x * B + i, gy = y * B + j, gz = z * B + k;
                            if (gx < l1.dims[0] && gy < l1.dims[1] && gz < l1.dims[2])
                                dense1[gx + l1.dims[0] * (gy + l1.dims[1] * gz)] = v[i + B * (j + B * k)];
                        }
            }
    auto at1 = [&](int64_t x, int64_t y, int64_t z) {
        x = std::clamp<int64_t>(x, 0, l1.dims[0] - 1);
        y = std::clamp<int64_t>(y, 0, l1.dims[1] - 1);
        z = std::clamp<int64_t>(z, 0, l1.dims[2] - 1);
        return dense1[x + l1.dims[0] * (y + l1.dims[1] * z)];
    };
    auto coarse = [&](double x0, double y0, double z0) {  // level-1 field at level-0 position
        double p[3] = {(x0 - 0.5) / 2, (y0 - 0.5) / 2, (z0 - 0.5) / 2};
        int64_t i0[3];
        double t[3];
        for (int a = 0; a < 3; ++a) {
            p[a] = std::clamp(p[a], 0.0, double(l1.dims[a] - 1));
            i0[a] = std::min<int64_t>(int64_t(std::floor(p[a])), int64_t(l1.dims[a]) - 2);
            t[a] = p[a] - double(i0[a]);
        }
        double v = 0;
        for (int i = 0; i < 8; ++i) {
            double w = 1;
            for (int a = 0; a < 3; ++a) w *= (i >> a & 1) ? t[a] : 1 - t[a];
            v += w * at1(i0[0] + (i & 1), i0[1] + (i >> 1 & 1), i0[2] + (i >> 2 & 1));
        }
        return v;
    };
    // Targets: x < 32 at level 0, x >= 32 at level 1 (level-0 bricks 2, 3).
    const auto& l0 = info.levels[0];
    std::vector<uint8_t> targets(size_t(l0.bricks[0]) * l0.bricks[1] * l0.bricks[2]);
    for (size_t i = 0; i < targets.size(); ++i) targets[i] = (i % l0.bricks[0]) >= 2 ? 1 : 0;
    streaming::MemoryBudget ledger;
    streaming::HostCache cache(*store, ledger, 128 * info.brickBytes());
    auto enc = streaming::chooseEncoding(info);
    streaming::BrickAssembler as(cache, enc);
    std::vector<uint32_t> words(streaming::computeLayout(B, enc.format, 1, {}).slotStrideWords);
    auto decodeAt = [&](int x, int y, int z) {
        size_t i = size_t(x) + E * (size_t(y) + E * size_t(z));
        uint32_t q = enc.format == streaming::AtlasFormat::U8 ? (words[i >> 2] >> ((i & 3) * 8)) & 0xFF
                                                              : (words[i >> 1] >> ((i & 1) * 16)) & 0xFFFF;
        return enc.decode(q);
    };
    ASSERT_TRUE(as.assemble({0, 1, 1, 1}, words, &targets));
    int bad = 0, checked = 0;
    double worstSameLevel = 0;
    auto dense0 = loadDense(*store);
    for (int z = 1; z < E - 1; ++z)
        for (int y = 1; y < E - 1; ++y) {
            // +x apron face at level-0 x = 32: the border with the level-1 region.
            const double x0 = 32, y0 = 16 + y - 1, z0 = 16 + z - 1;
            const double want = coarse(x0, y0, z0);
            if (std::abs(decodeAt(E - 1, y, z) - want) > enc.scale * 0.5 + 1e-9) ++bad;
            worstSameLevel = std::max(worstSameLevel, std::abs(dense0.at(32, int64_t(y0), int64_t(z0)) - want));
            ++checked;
            // The -x apron (level-0 neighbour) keeps level-0 data.
            if (std::abs(decodeAt(0, y, z) - dense0.at(15, int64_t(y0), int64_t(z0))) > enc.scale * 0.5 + 1e-9) ++bad;
        }
    EXPECT_EQ(bad, 0) << "of " << checked;
    std::printf("[ figures ] seam: largest jump a same-level apron would leave at the border: %.3g (data range %.3g)\n",
                worstSameLevel, info.valueRange[1] - info.valueRange[0]);
    EXPECT_GT(worstSameLevel, 2 * enc.scale) << "the test field differs between the levels at the border";
    // The signature notices the neighbour's level.
    auto same = targets;
    std::fill(same.begin(), same.end(), 0);
    EXPECT_NE(streaming::BrickAssembler::apronSignature(info, {0, 1, 1, 1}, targets),
              streaming::BrickAssembler::apronSignature(info, {0, 1, 1, 1}, same));
}

// On the device: a budget too small for level 0 everywhere mixes levels; the
// image is closer to the level-0 reference than the all-level-1 image is,
// and its error stays near the level-1 approximation error (no seam adds to it).
TEST_F(Lod, MixedLevelsAreCloserToTheReferenceThanTheCoarseLevel) {
    auto store = sceneStore("marschner-lobb", 64, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    render::FrameSettings fs;
    fs.width = fs.height = 80;
    fs.technique = &illumination::eaTechnique();
    auto g = render::geometryOf(store->info());
    fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
    auto ref = renderReference(loadDense(*store), tf, fs);

    render::PoolOptions coarseOpts;
    coarseOpts.level = 1;
    render::Renderer coarse(ctx());
    coarse.setVolume(*store, tf, coarseOpts);
    auto ec = compare(coarse.render(fs).rgba, ref);

    streaming::MemoryBudget ledger;
    render::PoolOptions po;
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
    auto em = compare(f.rgba, ref);
    std::printf("[ figures ] vs level-0 reference: all level 1 RMSE %.3g, mixed (%llu/%llu regions at 0/1) RMSE %.3g\n",
                ec.relativeRmse, (unsigned long long)sel.regionsPerLevel[0], (unsigned long long)sel.regionsPerLevel[1],
                em.relativeRmse);
    EXPECT_LT(em.relativeRmse, ec.relativeRmse);
    if (!(em.relativeRmse < ec.relativeRmse))
        ADD_FAILURE() << writeFailureImages("Lod.Mixed", fs.width, fs.height, f.rgba, ref);
}

}  // namespace
}  // namespace svi::test
