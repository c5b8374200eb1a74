// walkBricks (streaming/brick_walk.h): the out-of-core path of compute passes.
// Halo voxels equal the dense level (clamped at the volume border), the order
// along a direction puts every upstream neighbour first, the neighbourhood
// buffer is in the ledger, corrupt bricks are skipped and counted.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <tuple>

#include "reference/model_reference.h"
#include "sparse/errors.h"
#include "streaming/brick_walk.h"
#include "test_util.h"

namespace svi::test {
namespace {

using streaming::HostCache;
using streaming::MemoryBudget;
using streaming::WalkOptions;

TEST(BrickWalk, HaloEqualsTheDenseLevelClampedAtTheBorder) {
    ScratchDir dir;
    auto store = writeScene(dir, "phantom", 40, 16);  // partial bricks at the far border
    const auto& info = store->info();
    const reference::DenseLevels dense(*store);
    MemoryBudget ledger;
    HostCache cache(*store, ledger, 40 * info.brickBytes());
    for (uint32_t level : {0u, 1u})
        for (uint32_t halo : {0u, 1u, 5u, 16u}) {
            WalkOptions o;
            o.level = level;
            o.halo = halo;
            o.filter = [](const sparse::BrickKey&) { return true; };  // background bricks too
            uint64_t bad = 0;
            const int B = int(info.brickSize), h = int(halo);
            auto st = streaming::walkBricks(cache, ledger, o, [&](const streaming::Neighbourhood& n) {
                EXPECT_EQ(n.edge(), uint32_t(B + 2 * h));
                for (int z = -h; z < B + h; ++z)
                    for (int y = -h; y < B + h; ++y)
                        for (int x = -h; x < B + h; ++x) {
                            const double want = dense.at(level, int64_t(n.key().x) * B + x, int64_t(n.key().y) * B + y,
                                                         int64_t(n.key().z) * B + z);
                            if (double(n.at(x, y, z)) != double(float(want))) ++bad;
                        }
            });
            EXPECT_EQ(bad, 0u) << "level " << level << " halo " << halo;
            EXPECT_EQ(st.visited, info.levels[level].totalBricks);
            EXPECT_EQ(st.corrupt, 0u);
        }
    cache.checkInvariants();
}

TEST(BrickWalk, DefaultVisitsStoredBricksInStorageOrder) {
    ScratchDir dir;
    auto store = writeScene(dir, "sparse", 96, 16);
    MemoryBudget ledger;
    HostCache cache(*store, ledger, 40 * store->info().brickBytes());
    std::vector<sparse::BrickKey> seen;
    auto st = streaming::walkBricks(cache, ledger, {}, [&](const streaming::Neighbourhood& n) { seen.push_back(n.key()); });
    EXPECT_EQ(seen.size(), store->info().levels[0].storedBricks);
    EXPECT_LT(seen.size(), store->info().levels[0].totalBricks) << "the scene leaves bricks empty";
    EXPECT_EQ(st.visited, seen.size());
    for (size_t i = 1; i < seen.size(); ++i)
        EXPECT_LT(std::tie(seen[i - 1].z, seen[i - 1].y, seen[i - 1].x), std::tie(seen[i].z, seen[i].y, seen[i].x));
    for (const auto& k : seen) EXPECT_TRUE(store->stats(k).has_value());
}

// A sweep along a direction (the light's, for piecewise integration) visits
// each brick after all of its 26 neighbours that lie upstream.
TEST(BrickWalk, OrderAlongADirectionPutsUpstreamNeighboursFirst) {
    ScratchDir dir;
    auto store = writeScene(dir, "cloud", 96, 16);
    for (std::array<double, 3> d : {std::array<double, 3>{1, 0.5, -0.25}, {0, 0, 1}, {-1, -1, -1}}) {
        WalkOptions o;
        o.direction = d;
        o.filter = [](const sparse::BrickKey&) { return true; };
        auto order = streaming::walkOrder(*store, o);
        std::map<std::tuple<uint32_t, uint32_t, uint32_t>, size_t> pos;
        for (size_t i = 0; i < order.size(); ++i) pos[std::make_tuple(order[i].x, order[i].y, order[i].z)] = i;
        int violations = 0;
        for (size_t i = 0; i < order.size(); ++i)
            for (int dz = -1; dz <= 1; ++dz)
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        if (dx * d[0] + dy * d[1] + dz * d[2] >= 0) continue;  // not upstream
                        auto it = pos.find(std::make_tuple(uint32_t(int(order[i].x) + dx), uint32_t(int(order[i].y) + dy), uint32_t(int(order[i].z) + dz)));
                        if (it != pos.end() && it->second > i) ++violations;
                    }
        EXPECT_EQ(violations, 0) << d[0] << "," << d[1] << "," << d[2];
    }
}

// An order of the caller's (pwi's sweep outwards from a point light: the
// L1 distance of a brick to it) takes precedence over a direction: the
// walk is sorted by it, ties in storage order.
TEST(BrickWalk, AnOrderKeySortsTheWalk) {
    ScratchDir dir;
    auto store = writeScene(dir, "cloud", 96, 16);
    WalkOptions o;
    o.direction = std::array<double, 3>{1, 0, 0};
    o.order = [](const sparse::BrickKey& k) { return std::abs(k.x - 2.5) + std::abs(k.y - 1.0) + std::abs(k.z - 4.0); };
    o.filter = [](const sparse::BrickKey&) { return true; };
    const auto order = streaming::walkOrder(*store, o);
    ASSERT_EQ(order.size(), 6u * 6u * 6u);
    auto storage = [](const sparse::BrickKey& k) { return std::make_tuple(k.z, k.y, k.x); };
    for (size_t i = 1; i < order.size(); ++i) {
        const double a = o.order(order[i - 1]), b = o.order(order[i]);
        EXPECT_LE(a, b) << i;
        if (a == b) {
            EXPECT_LT(storage(order[i - 1]), storage(order[i])) << i;
        }
    }
}

TEST(BrickWalk, NeighbourhoodBufferIsInTheLedger) {
    ScratchDir dir;
    auto store = writeScene(dir, "phantom", 64, 16);
    const uint64_t bb = store->info().brickBytes();
    const uint64_t cacheBytes = (HostCache::kMinSlots + 1) * bb;  // + the shared background brick
    const uint64_t buffer = 18ull * 18 * 18 * sizeof(float);
    {
        MemoryBudget ledger(cacheBytes + buffer);
        HostCache cache(*store, ledger, cacheBytes);
        auto st = streaming::walkBricks(cache, ledger, {}, [&](const streaming::Neighbourhood&) {
            EXPECT_EQ(ledger.byOwner().at("brick walk"), buffer);
        });
        EXPECT_GT(st.visited, 0u);
        EXPECT_EQ(ledger.peak(), cacheBytes + buffer);
        EXPECT_EQ(ledger.used(), cacheBytes) << "released after the walk";
    }
    MemoryBudget tight(cacheBytes + buffer - 1);
    HostCache cache(*store, tight, cacheBytes);
    EXPECT_THROW(streaming::walkBricks(cache, tight, {}, [](const streaming::Neighbourhood&) {}), streaming::BudgetError);
    WalkOptions big;
    big.halo = 17;
    EXPECT_THROW(streaming::walkBricks(cache, tight, big, [](const streaming::Neighbourhood&) {}), svi::InputError)
        << "a halo wider than a brick";
}

TEST(BrickWalk, CorruptBricksAreSkippedAndCounted) {
    ScratchDir dir;
    writeScene(dir, "cloud", 64, 16, "good.vdb");
    auto store = corruptCopy(dir.file("good.vdb"), dir.file("bad.vdb"));
    MemoryBudget ledger;
    HostCache cache(*store, ledger, 64 * store->info().brickBytes());
    std::set<std::tuple<uint32_t, uint32_t, uint32_t>> seen;
    auto st = streaming::walkBricks(cache, ledger, {}, [&](const streaming::Neighbourhood& n) {
        seen.insert(std::make_tuple(n.key().x, n.key().y, n.key().z));
        for (float v : n.voxels()) ASSERT_TRUE(std::isfinite(v));
    });
    EXPECT_GT(st.corrupt, 0u);
    EXPECT_GT(st.visited, 0u);
    EXPECT_EQ(st.visited + st.corrupt, store->info().levels[0].storedBricks);
    for (const auto& k : store->storedBricks(0))
        EXPECT_EQ(seen.count(std::make_tuple(k.x, k.y, k.z)) == 1, !cache.isCorrupt(k));
}

}  // namespace
}  // namespace svi::test
