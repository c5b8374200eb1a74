// Brick pool layout, slots, page table, atlas encoding and aprons (no Vulkan).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <tuple>

#include "reference/model_reference.h"
#include "shaders/shared/frame_params.h"
#include "sparse/scenes.h"
#include "streaming/brick_assembler.h"
#include "streaming/brick_pool.h"
#include "streaming/memory_budget.h"
#include "test_util.h"

namespace svi::streaming {
namespace {

TEST(PoolLayout, SlotGridFitsTheImageLimitsAndWastesLessThanALayer) {
    PoolLimits lim;  // lavapipe: 4096 voxels per axis, 2 GiB per allocation
    for (uint64_t wanted : {1ull, 3ull, 65ull, 120ull, 121ull, 5000ull, 27000ull}) {
        auto l = computeLayout(32, AtlasFormat::U16, wanted, lim);
        EXPECT_EQ(l.slotEdge, 34u);
        EXPECT_EQ(l.slotStrideWords, 34u * 34 * 34 * 2 / 4);
        const uint64_t layer = uint64_t(l.gridX()) * l.gridY();
        EXPECT_EQ(l.capacity, layer * l.gridZ) << wanted;
        EXPECT_GE(l.capacity, wanted) << wanted;
        EXPECT_LT(l.capacity - wanted, layer) << wanted << ": more than a layer wasted";
        for (uint32_t e : l.extent()) EXPECT_LE(e, 4096u) << wanted;
        EXPECT_LE(l.totalBytes(), 2ull << 30);
    }
    // 2 GiB of u16 34^3 slots: 27306; the allocation limit caps it.
    auto big = computeLayout(32, AtlasFormat::U16, 100000, lim);
    EXPECT_LE(big.totalBytes(), 2ull << 30);
    EXPECT_GT(big.totalBytes(), (2ull << 30) - uint64_t(big.gridX()) * big.gridY() * big.slotBytes());
}

TEST(PoolLayout, BudgetAndImageLimitsCapTheCapacity) {
    PoolLimits lim;
    lim.budgetBytes = 10 * 39304;  // ten u8 slots of 34^3
    auto l = computeLayout(32, AtlasFormat::U8, 100, lim);
    EXPECT_LE(l.capacity, 10u);
    EXPECT_GE(l.capacity, 8u);
    EXPECT_LE(l.totalBytes(), lim.budgetBytes);
    lim.budgetBytes = 0;
    lim.maxImageDim = 3 * 34 + 10;  // three slots per axis, two of them a power of two
    l = computeLayout(32, AtlasFormat::U8, 100, lim);
    EXPECT_EQ(l.capacity, 2u * 2 * 3);
    lim.maxImageDim = 33;  // not even one slot
    EXPECT_EQ(computeLayout(32, AtlasFormat::U8, 100, lim).capacity, 0u);
}

TEST(BrickPool, SlotsAreReplaceableAndInvariantsHold) {
    auto l = computeLayout(32, AtlasFormat::U8, 3, {});
    ASSERT_EQ(l.capacity, 4u) << "a row of 4 slots";
    BrickPool pool(l, {4, 4, 4});
    auto a = pool.acquire({0, 0, 0, 0});
    auto b = pool.acquire({0, 1, 0, 0});
    auto c = pool.acquire({1, 1, 1, 1});
    auto fourth = pool.acquire({0, 3, 0, 0});
    ASSERT_TRUE(a && b && c && fourth);
    EXPECT_FALSE(pool.acquire({0, 2, 0, 0})) << "full";
    // Slot s sits at grid cell (s % gx, s / gx % gy, s / (gx gy)).
    const auto addr = pool.address(*c);
    EXPECT_EQ(addr.x, (*c % l.gridX()) * 34);
    EXPECT_EQ(addr.y, (*c / l.gridX() % l.gridY()) * 34);
    EXPECT_EQ(addr.z, (*c / (l.gridX() * l.gridY())) * 34);
    pool.map({0, 0, 0, 0}, true);
    pool.map({1, 1, 1, 1}, true);  // covers level-0 bricks 2..3 per axis
    pool.checkInvariants();
    uint32_t e = pool.pageTable()[2 + 4 * (3 + 4 * 2)];
    EXPECT_EQ(e & gpu::kPageSlotMask, *c + 1);
    EXPECT_EQ((e >> gpu::kPageLevelShift) & gpu::kPageLevelMask, 1u);
    EXPECT_TRUE(e & gpu::kPageVisibleBit);
    // Blend bits: (1,1,1) has the level-1 brick at its +x+y+z corner; (0,0,0)
    // has no resident neighbour of another level; (2,2,2) is inside level 1.
    auto at = [&](uint32_t x, uint32_t y, uint32_t z) { return pool.pageTable()[x + 4 * (y + 4 * z)]; };
    EXPECT_TRUE(at(1, 1, 1) & gpu::kPageBlendBit);
    EXPECT_FALSE(at(0, 0, 0) & gpu::kPageBlendBit);
    EXPECT_FALSE(at(2, 2, 2) & gpu::kPageBlendBit);
    pool.release({1, 1, 1, 1});
    pool.checkInvariants();
    EXPECT_EQ(pool.pageTable()[2 + 4 * (3 + 4 * 2)] & gpu::kPageSlotMask, 0u);
    EXPECT_FALSE(at(1, 1, 1) & gpu::kPageBlendBit) << "the neighbour went";
    auto d = pool.acquire({0, 3, 3, 3});
    ASSERT_TRUE(d);
    EXPECT_EQ(*d, *c) << "the freed slot is reused";
    EXPECT_NE(pool.dumpJson().find("\"resident\":4"), std::string::npos);
    EXPECT_THROW(pool.acquire({0, 3, 3, 3}), std::logic_error);
}

// The streamed page table against the rule in docs/streaming.md, recomputed
// here from the targets and the resident set the test itself keeps (it reads
// nothing of the pool but its table): an invisible entry has no slot and no
// visible bit; a visible one points to its finest resident ancestor at or
// above its target (none: no slot, the target's level) with the refine bit
// while that is coarser than the target; the blend bit marks the entries
// with a visible, resident +side neighbour (of the 7) at another level.
// Random targets, acquisitions and releases, each followed by the refresh
// the device pool does; the table is compared after every one.
TEST(BrickPool, StreamedPageTableFollowsTheDocumentedRule) {
    const std::array<uint32_t, 3> dims{5, 4, 3};  // partial coarse bricks on every axis
    const uint32_t top = 3;                       // 2^(top) >= 5: one brick covers the volume
    auto l = computeLayout(16, AtlasFormat::U8, 24, {});
    BrickPool pool(l, dims);
    using Key = std::tuple<uint32_t, uint32_t, uint32_t, uint32_t>;  // level, x, y, z
    std::map<Key, uint32_t> resident;
    std::vector<uint8_t> targets(dims[0] * dims[1] * size_t(dims[2]));
    std::mt19937 rng(7);
    auto randomTargets = [&] {
        for (auto& t : targets) {
            const uint32_t r = rng() % 6;
            t = r == 5 ? BrickPool::kInvisible : uint8_t(std::min(r, top));
        }
    };
    auto expectedEntry = [&](uint32_t x, uint32_t y, uint32_t z) -> uint32_t {
        const uint8_t t = targets[x + dims[0] * (y + dims[1] * z)];
        if (t == BrickPool::kInvisible) return 0;
        for (uint32_t lv = t; lv <= top; ++lv) {
            auto it = resident.find({lv, x >> lv, y >> lv, z >> lv});
            if (it == resident.end()) continue;
            return (it->second + 1) | (lv << 24) | 0x80000000u | (lv != t ? 0x40000000u : 0u);
        }
        return (uint32_t(t) << 24) | 0x80000000u | 0x40000000u;
    };
    auto check = [&](const std::string& after) {
        std::vector<uint32_t> want(targets.size());
        for (uint32_t z = 0; z < dims[2]; ++z)
            for (uint32_t y = 0; y < dims[1]; ++y)
                for (uint32_t x = 0; x < dims[0]; ++x) want[x + dims[0] * (y + dims[1] * z)] = expectedEntry(x, y, z);
        int wrong = 0;
        for (uint32_t z = 0; z < dims[2]; ++z)
            for (uint32_t y = 0; y < dims[1]; ++y)
                for (uint32_t x = 0; x < dims[0]; ++x) {
                    const size_t i = x + dims[0] * (y + dims[1] * z);
                    uint32_t w = want[i];
                    for (uint32_t c = 1; c < 8; ++c) {
                        const uint32_t nx = x + (c & 1), ny = y + (c >> 1 & 1), nz = z + (c >> 2);
                        if (nx >= dims[0] || ny >= dims[1] || nz >= dims[2]) continue;
                        const uint32_t n = want[nx + dims[0] * (ny + dims[1] * nz)];
                        const bool usable = (n & 0x80000000u) && (n & 0x00FFFFFFu);
                        if (usable && (n >> 24 & 0x1Fu) != (want[i] >> 24 & 0x1Fu)) w |= 0x20000000u;
                    }
                    if (pool.pageTable()[i] != w && wrong++ < 3)
                        ADD_FAILURE() << "after " << after << ": entry (" << x << "," << y << "," << z << ") is 0x"
                                      << std::hex << pool.pageTable()[i] << ", the rule gives 0x" << w;
                }
        // mapsOtherLevels: some visible entry with a slot of another level.
        for (uint32_t l = 0; l <= top; ++l) {
            bool other = false;
            for (uint32_t e : want) other |= (e & 0x80000000u) && (e & 0x00FFFFFFu) && (e >> 24 & 0x1Fu) != l;
            if (pool.mapsOtherLevels(l) != other && wrong++ < 3)
                ADD_FAILURE() << "after " << after << ": mapsOtherLevels(" << l << ") is " << !other;
        }
        return wrong == 0;
    };
    randomTargets();
    pool.setTargets(targets);
    ASSERT_TRUE(check("the first targets"));
    for (int step = 0; step < 400; ++step) {
        const uint32_t r = rng() % 10;
        std::string what;
        if (r == 0) {
            randomTargets();
            pool.setTargets(targets);
            what = "new targets";
        } else if (r < 6 || resident.empty()) {
            const uint32_t lv = rng() % (top + 1), n = 1u << lv;
            const Key k{lv, rng() % ((dims[0] + n - 1) / n), rng() % ((dims[1] + n - 1) / n), rng() % ((dims[2] + n - 1) / n)};
            if (resident.count(k)) continue;
            const sparse::BrickKey bk{std::get<0>(k), std::get<1>(k), std::get<2>(k), std::get<3>(k)};
            auto s = pool.acquire(bk);
            if (!s) continue;
            resident[k] = *s;
            pool.refresh(bk);
            what = "acquiring a level-" + std::to_string(lv) + " brick";
        } else {
            auto it = resident.begin();
            std::advance(it, rng() % resident.size());
            const Key k = it->first;
            resident.erase(it);
            pool.release({std::get<0>(k), std::get<1>(k), std::get<2>(k), std::get<3>(k)});
            what = "releasing a level-" + std::to_string(std::get<0>(k)) + " brick";
        }
        ASSERT_TRUE(check(what + " (step " + std::to_string(step) + ")"));
    }
    EXPECT_GT(pool.blendEntries(), 0u) << "the sequence ends with mixed levels";
}

TEST(AtlasEncoding, ExactForSmallIntegersNormalisedOtherwise) {
    sparse::StoreInfo info;
    info.type = sparse::ValueType::U8;
    auto e = chooseEncoding(info);
    EXPECT_EQ(e.format, AtlasFormat::U8);
    EXPECT_EQ(e.decode(e.encode(200)), 200);
    info.type = sparse::ValueType::I16;
    e = chooseEncoding(info);
    EXPECT_EQ(e.decode(e.encode(-1234)), -1234);
    info.type = sparse::ValueType::F32;
    info.valueRange = {-2, 6};
    e = chooseEncoding(info);
    EXPECT_EQ(e.format, AtlasFormat::U16);
    EXPECT_NEAR(e.decode(e.encode(1.2345)), 1.2345, 8.0 / 65535);
    EXPECT_EQ(e.encode(1e9), 65535u);
    EXPECT_EQ(e.encode(std::nan("")), 0u);
}

TEST(MemoryBudget, RefusesBeyondTheLimitAndTracksThePeak) {
    MemoryBudget b(100);
    EXPECT_TRUE(b.tryAcquire(60, "atlas"));
    EXPECT_FALSE(b.tryAcquire(50, "cache"));
    EXPECT_TRUE(b.tryAcquire(40, "cache"));
    b.release(60, "atlas");
    EXPECT_EQ(b.used(), 40u);
    EXPECT_EQ(b.peak(), 100u);
    EXPECT_THROW(b.release(41, "cache"), std::logic_error);
}

// Every voxel of an assembled slot, apron included, equals the level's voxel
// at that position clamped to the volume.
TEST(BrickAssembler, ApronsComeFromNeighboursAndClampAtTheBorder) {
    test::ScratchDir dir;
    auto src = sparse::makeScene("phantom", 40);
    sparse::WriteOptions wo;
    wo.brickSize = 16;
    sparse::writeStore(*src, dir.file("p.vdb"), wo);
    auto store = sparse::Store::open(dir.file("p.vdb"));
    const reference::DenseLevels dense(*store);
    auto enc = chooseEncoding(store->info());
    MemoryBudget budget;
    HostCache cache(*store, budget, 64 * store->info().brickBytes());
    BrickAssembler as(cache, enc);
    const int B = 16, E = 18;
    std::vector<uint32_t> words(computeLayout(B, enc.format, 1, {}).slotStrideWords);
    for (sparse::BrickKey k : {sparse::BrickKey{0, 0, 0, 0}, sparse::BrickKey{0, 1, 1, 1}, sparse::BrickKey{0, 2, 1, 2}}) {
        ASSERT_TRUE(as.assemble(k, words));
        int bad = 0;
        for (int z = 0; z < E; ++z)
            for (int y = 0; y < E; ++y)
                for (int x = 0; x < E; ++x) {
                    size_t i = x + E * (y + E * z);
                    uint32_t q = enc.format == AtlasFormat::U8 ? (words[i >> 2] >> ((i & 3) * 8)) & 0xFF
                                                               : (words[i >> 1] >> ((i & 1) * 16)) & 0xFFFF;
                    double want = dense.at(0, int64_t(k.x) * B + x - 1, int64_t(k.y) * B + y - 1, int64_t(k.z) * B + z - 1);
                    if (std::abs(enc.decode(q) - want) > enc.scale * 0.5 + 1e-9) ++bad;
                }
        EXPECT_EQ(bad, 0) << "brick " << k.x << "," << k.y << "," << k.z;
    }
    auto r = as.neighbourhoodRange({0, 1, 1, 1});
    EXPECT_LE(r[0], r[1]);
}

}  // namespace
}  // namespace svi::streaming
