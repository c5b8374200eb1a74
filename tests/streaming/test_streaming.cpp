// Streaming layer (issue 4): the ledger, the host brick cache, the store
// reader's bounded chunk cache (released memory measured in the resident
// set), and on the device: ray-guided loading that refines to the image of
// the fully resident pool, replacement under a small atlas, corrupt bricks.
#include <gtest/gtest.h>
#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <thread>

#include "gpu_fixture.h"
#include "reference/model_reference.h"
#include "render/renderer.h"
#include "shaders/shared/frame_params.h"
#include "sparse/errors.h"
#include "sparse/slab_source.h"
#include "sparse/types.h"
#include "streaming/brick_assembler.h"
#include "streaming/brick_pool.h"
#include "streaming/host_cache.h"
#include "streaming/memory_budget.h"

namespace svi::test {
namespace {

using streaming::HostCache;
using streaming::MemoryBudget;

/// Resident set of this process now (/proc/self/statm: anonymous and file pages).
uint64_t residentBytes() {
    std::ifstream f("/proc/self/statm");
    uint64_t size = 0, resident = 0;
    f >> size >> resident;
    return resident * uint64_t(::sysconf(_SC_PAGESIZE));
}

TEST(MemoryBudget, ReservationsReleaseOnDestructionAndTrackOwnerPeaks) {
    MemoryBudget b(100);
    {
        auto r = b.reserve(60, "atlas");
        ASSERT_TRUE(r);
        EXPECT_FALSE(b.reserve(41, "cache")) << "60 + 41 exceeds 100";
        auto moved = std::move(*r);
        EXPECT_EQ(b.used(), 60u);
    }
    EXPECT_EQ(b.used(), 0u);
    EXPECT_EQ(b.peak(), 60u);
    EXPECT_EQ(b.peakByOwner().at("atlas"), 60u);
}

TEST(HostCache, EvictsLeastRecentlyUsedAndKeepsPinned) {
    ScratchDir dir;
    auto store = writeScene(dir, "phantom", 64, 16);
    const uint64_t bb = store->info().brickBytes();
    MemoryBudget ledger(64 * bb);
    EXPECT_THROW(HostCache(*store, ledger, 10 * bb), streaming::BudgetError) << "fewer than kMinSlots";
    HostCache cache(*store, ledger, (HostCache::kMinSlots + 1) * bb, 1);
    EXPECT_EQ(ledger.byOwner().at("host brick cache"), (HostCache::kMinSlots + 1) * bb);
    auto keys = store->storedBricks(0);
    ASSERT_GT(keys.size(), HostCache::kMinSlots + 4);
    std::vector<std::byte> direct(bb);
    auto pinned = cache.get(keys[0]);
    ASSERT_TRUE(pinned.ok());
    for (size_t i = 1; i < keys.size(); ++i) {
        auto p = cache.get(keys[i]);
        ASSERT_TRUE(p.ok());
        store->read(keys[i], direct);
        ASSERT_TRUE(std::equal(direct.begin(), direct.end(), p.data().begin())) << "brick " << i;
        cache.checkInvariants();
    }
    EXPECT_TRUE(cache.cached(keys[0])) << "a pinned brick is never evicted";
    EXPECT_FALSE(cache.cached(keys[1])) << "the least recently used brick went first";
    EXPECT_TRUE(cache.cached(keys.back()));
    EXPECT_GE(cache.stats().evictions, keys.size() - HostCache::kMinSlots);
    // Asynchronous loaders: prefetched bricks arrive without a get().
    pinned.reset();
    cache.prefetch(keys[1]);
    cache.prefetch(keys[2]);
    cache.drain();
    EXPECT_TRUE(cache.cached(keys[1]) && cache.cached(keys[2]));
    cache.checkInvariants();
    EXPECT_NE(cache.dumpJson().find("\"lru\""), std::string::npos);
}

TEST(HostCache, CorruptBrickIsReportedOnceAndMissing) {
    ScratchDir dir;
    writeScene(dir, "cloud", 64, 16, "good.vdb");
    auto store = corruptCopy(dir.file("good.vdb"), dir.file("bad.vdb"));
    MemoryBudget ledger;
    HostCache cache(*store, ledger, 64 * store->info().brickBytes(), 2);
    int bad = 0, good = 0;
    for (uint32_t l = 0; l < store->info().levels.size(); ++l)
        for (const auto& k : store->storedBricks(l)) {
            auto p = cache.get(k);
            (p.ok() ? good : bad)++;
            auto again = cache.get(k);
            EXPECT_EQ(again.ok(), p.ok());
        }
    EXPECT_GT(bad, 0);
    EXPECT_GT(good, 0);
    EXPECT_EQ(cache.corruptReports().size(), size_t(bad)) << "one report per corrupt brick";
    EXPECT_NE(cache.corruptReports()[0].find("bad.vdb"), std::string::npos) << "the report names the file";
    cache.checkInvariants();
}

// Prefetching is a bounded lookahead: with every brick prefetched the
// loaders read maxAhead() of them and wait until get() asks for one;
// drain() reads the rest. prefetchNow() bricks are read at once and equal
// direct reads.
TEST(HostCache, PrefetchReadsABoundedLookahead) {
    ScratchDir dir;
    auto store = writeScene(dir, "phantom", 128, 16);
    const uint64_t bb = store->info().brickBytes();
    MemoryBudget ledger;
    HostCache cache(*store, ledger, 257 * bb, 1);
    const auto keys = store->storedBricks(0);
    ASSERT_GT(keys.size(), 2 * size_t(cache.maxAhead()) + 8);
    for (const auto& k : keys) cache.prefetch(k);
    // waitIdle() returns once the loaders can read nothing more, so the
    // counts below are exact, with no timing involved.
    cache.waitIdle();
    EXPECT_EQ(cache.stats().loads, cache.maxAhead()) << "the loaders stop at the lookahead";
    {
        auto p = cache.get(keys[0]);
        ASSERT_TRUE(p.ok());
    }
    cache.waitIdle();
    EXPECT_EQ(cache.stats().loads, cache.maxAhead() + 1) << "one asked for, one more read ahead";
    cache.checkInvariants();
    cache.drain();
    EXPECT_EQ(cache.stats().loads, keys.size()) << "drain() reads everything queued";

    HostCache fresh(*store, ledger, 64 * bb, 1);
    const std::vector<sparse::BrickKey> next(keys.end() - 20, keys.end());
    fresh.prefetchNow(next);
    std::vector<std::byte> direct(bb);
    for (const auto& k : next) {
        auto p = fresh.get(k);
        ASSERT_TRUE(p.ok());
        store->read(k, direct);
        EXPECT_TRUE(std::equal(direct.begin(), direct.end(), p.data().begin()));
    }
    fresh.checkInvariants();
}

namespace {
/// Every code of every assembled slot of a store of type T (random values,
/// dims not a multiple of the brick) equals AtlasEncoding::encode of the
/// level-0 voxel at that position clamped to the volume, and the slot's
/// padding is zero: the row-wise fill is exactly the per-voxel definition.
template <class T>
void expectSlotsEncodeEveryVoxel(sparse::ValueType type, double lo, double hi) {
    ScratchDir dir;
    sparse::VolumeInfo vi;
    vi.dims = {37, 29, 23};
    vi.type = type;
    std::vector<T> v(sparse::voxelCount(vi.dims));
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(lo, hi);
    for (auto& x : v) x = T(u(rng));
    auto src = sparse::memorySource(vi, std::as_bytes(std::span(v)));
    sparse::WriteOptions wo;
    wo.brickSize = 16;
    sparse::writeStore(*src, dir.file("t.vdb"), wo);
    auto store = sparse::Store::open(dir.file("t.vdb"));
    const auto enc = streaming::chooseEncoding(store->info());
    MemoryBudget ledger;
    HostCache cache(*store, ledger, 64 * store->info().brickBytes(), 1);
    streaming::BrickAssembler assembler(cache, enc);
    const int B = 16, E = B + 2;
    const auto& d = vi.dims;
    std::vector<uint32_t> words(streaming::computeLayout(B, enc.format, 1, {}).slotStrideWords);
    const size_t used = size_t(E) * E * E * enc.bytesPerVoxel();
    for (const auto& k : store->storedBricks(0)) {
        std::fill(words.begin(), words.end(), 0xFFFFFFFFu);
        ASSERT_TRUE(assembler.assemble(k, words));
        const auto* bytes = reinterpret_cast<const unsigned char*>(words.data());
        int bad = 0;
        for (int z = 0; z < E; ++z)
            for (int y = 0; y < E; ++y)
                for (int x = 0; x < E; ++x) {
                    auto at = [](int64_t g, uint64_t n) { return uint64_t(std::clamp<int64_t>(g, 0, int64_t(n) - 1)); };
                    const uint64_t gx = at(int64_t(k.x) * B + x - 1, d[0]), gy = at(int64_t(k.y) * B + y - 1, d[1]),
                                   gz = at(int64_t(k.z) * B + z - 1, d[2]);
                    const uint32_t want = enc.encode(double(v[gx + d[0] * (gy + d[1] * gz)]));
                    const size_t i = size_t(x) + size_t(E) * (size_t(y) + size_t(E) * size_t(z));
                    const uint32_t got = enc.format == streaming::AtlasFormat::U8 ? bytes[i] : bytes[2 * i] | bytes[2 * i + 1] << 8;
                    bad += got != want;
                }
        for (size_t b = used; b < words.size() * 4; ++b) bad += bytes[b] != 0;
        ASSERT_EQ(bad, 0) << "brick " << k.x << "," << k.y << "," << k.z;
    }
}
}  // namespace

// neighbourhoodRange decides what is skipped (a brick the transfer function
// makes transparent over it) and what is loaded. It must equal the min and
// max of the dense level over the brick and its 26 neighbours (clamped at the
// volume's border), computed here from every voxel Store::read returns for
// every brick, stored or not, at levels 0 and 1 of a scene with empty regions
// and partial bricks at the far border.
TEST(NeighbourhoodRange, EqualsTheDenseMinMaxOverTheBrickAndItsNeighbours) {
    ScratchDir dir;
    auto store = writeScene(dir, "sparse", 136, 16);
    const auto& info = store->info();
    const uint32_t B = info.brickSize;
    std::vector<std::byte> buf(info.brickBytes());
    for (uint32_t l : {0u, 1u}) {
        SCOPED_TRACE("level " + std::to_string(l));
        const auto& lv = info.levels[l];
        const auto nb = lv.bricks;
        ASSERT_LT(lv.storedBricks, lv.totalBricks) << "the scene has empty bricks";
        ASSERT_NE(lv.dims[0] % B, 0u) << "and partial ones";
        // Each brick's own min and max over its voxels inside the level.
        std::vector<std::array<double, 2>> own(lv.totalBricks, {INFINITY, -INFINITY});
        auto at = [&](uint32_t x, uint32_t y, uint32_t z) -> std::array<double, 2>& {
            return own[(size_t(z) * nb[1] + y) * nb[0] + x];
        };
        for (uint32_t bz = 0; bz < nb[2]; ++bz)
            for (uint32_t by = 0; by < nb[1]; ++by)
                for (uint32_t bx = 0; bx < nb[0]; ++bx) {
                    store->read({l, bx, by, bz}, buf);
                    auto& r = at(bx, by, bz);
                    for (uint32_t k = 0; k < B && bz * B + k < lv.dims[2]; ++k)
                        for (uint32_t j = 0; j < B && by * B + j < lv.dims[1]; ++j)
                            for (uint32_t i = 0; i < B && bx * B + i < lv.dims[0]; ++i) {
                                const double v = sparse::valueAt(info.type, buf.data(), (size_t(k) * B + j) * B + i);
                                r[0] = std::min(r[0], v);
                                r[1] = std::max(r[1], v);
                            }
                }
        uint32_t widened = 0, emptyNextToData = 0;
        for (uint32_t bz = 0; bz < nb[2]; ++bz)
            for (uint32_t by = 0; by < nb[1]; ++by)
                for (uint32_t bx = 0; bx < nb[0]; ++bx) {
                    double lo = INFINITY, hi = -INFINITY;
                    for (int dz = -1; dz <= 1; ++dz)
                        for (int dy = -1; dy <= 1; ++dy)
                            for (int dx = -1; dx <= 1; ++dx) {
                                const int64_t x = int64_t(bx) + dx, y = int64_t(by) + dy, z = int64_t(bz) + dz;
                                if (x < 0 || y < 0 || z < 0 || x >= nb[0] || y >= nb[1] || z >= nb[2]) continue;
                                lo = std::min(lo, at(uint32_t(x), uint32_t(y), uint32_t(z))[0]);
                                hi = std::max(hi, at(uint32_t(x), uint32_t(y), uint32_t(z))[1]);
                            }
                    const auto nr = streaming::neighbourhoodRange(*store, {l, bx, by, bz});
                    EXPECT_EQ(nr[0], lo) << "brick " << bx << "," << by << "," << bz;
                    EXPECT_EQ(nr[1], hi) << "brick " << bx << "," << by << "," << bz;
                    widened += nr != at(bx, by, bz);
                    emptyNextToData += !store->stats({l, bx, by, bz}) && hi > info.background;
                }
        // The scene exercises what the neighbours add.
        EXPECT_GT(widened, 0u);
        EXPECT_GT(emptyNextToData, 0u);
        std::printf("[ figures ] level %u: %llu of %llu bricks stored, %u widened by a neighbour, %u empty next to data\n",
                    l, (unsigned long long)lv.storedBricks, (unsigned long long)lv.totalBricks, widened, emptyNextToData);
    }
}

TEST(BrickAssembler, SlotsEncodeEveryVoxelForEveryType) {
    expectSlotsEncodeEveryVoxel<uint8_t>(sparse::ValueType::U8, 0, 255);
    expectSlotsEncodeEveryVoxel<int8_t>(sparse::ValueType::I8, -128, 127);
    expectSlotsEncodeEveryVoxel<uint16_t>(sparse::ValueType::U16, 0, 65535);
    expectSlotsEncodeEveryVoxel<int16_t>(sparse::ValueType::I16, -32768, 32767);
    expectSlotsEncodeEveryVoxel<uint32_t>(sparse::ValueType::U32, 0, 4.0e9);
    expectSlotsEncodeEveryVoxel<int32_t>(sparse::ValueType::I32, -2.0e9, 2.0e9);
    expectSlotsEncodeEveryVoxel<float>(sparse::ValueType::F32, -3.5, 100.25);
    expectSlotsEncodeEveryVoxel<double>(sparse::ValueType::F64, -1e10, 1e10);
}

// The reader keeps no voxels: a read decodes the brick's leaf buffers from
// the file (pread, no mapping) into the caller's buffer, and the cache holds
// per open chunk only where each leaf lies, bounded in bytes after every
// read. Reading all of level 0 (64 MiB of int32 leaves once decoded, noise
// that compresses badly) leaves the resident set where it was.
TEST(StoreReaderCache, BoundedInBytesAndReleasesResidentMemory) {
    ScratchDir dir;
    auto store = writeScene(dir, "marschner-lobb", 256, 32);
    std::vector<std::byte> brick(store->info().brickBytes());
    auto keys = store->storedBricks(0);
    ASSERT_GE(keys.size(), 400u);

    store->setCacheLimit(1ull << 30);
    ::malloc_trim(0);
    const uint64_t before = residentBytes();
    uint64_t worst = before;
    for (const auto& k : keys) {
        store->read(k, brick);
        worst = std::max(worst, residentBytes());
    }
    const auto unbounded = store->cacheStats();
    std::printf("[ figures ] reader cache unbounded: %.2f MiB held for %zu bricks, resident at most +%.1f MiB\n",
                unbounded.bytes / 1048576.0, keys.size(), (double(worst) - double(before)) / 1048576.0);
    EXPECT_LE(unbounded.bytes, 1ull << 20) << "leaf positions only, no leaves";
    EXPECT_EQ(unbounded.chunksDropped, 0u);
    // Measured +2.5 to +3.1 MiB (allocator and OpenVDB bookkeeping); holding
    // the decoded leaves or the file's pages would add tens of MiB.
    EXPECT_LE(worst, before + (5ull << 20)) << "no decoded leaves and no file pages stay resident";

    // A bound of about two of the eight chunks: reading everything again
    // drops and re-indexes chunks, never holding more than the bound, and
    // checks no chunk body a second time.
    const uint64_t limit = unbounded.bytes / 4;
    store->setCacheLimit(limit);
    EXPECT_LE(store->cacheStats().bytes, limit);
    std::vector<std::byte> again(brick.size());
    for (const auto& k : keys) {
        store->read(k, again);
        ASSERT_LE(store->cacheStats().bytes, limit);
    }
    EXPECT_GT(store->cacheStats().chunksDropped, 0u);
    EXPECT_GT(store->cacheStats().chunksOpened, unbounded.chunksOpened);
    EXPECT_EQ(store->cacheStats().bytesRead, unbounded.bytesRead) << "each chunk body is checked once";
    EXPECT_EQ(again, brick) << "the last brick reads the same after re-indexing";
}

class StreamingGpu : public GpuTest {
protected:
    render::FrameSettings settings(const sparse::Store& store, uint32_t w, uint32_t h) {
        render::FrameSettings fs;
        fs.technique = &illumination::eaTechnique();
        fs.width = w;
        fs.height = h;
        auto g = render::geometryOf(store.info());
        fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
        return fs;
    }
};

// Must show 2: when the budget holds the working set, the streamed image
// equals the fully resident one bit for bit (same jitter, same level, every
// brick a ray enters at its selected level once converged).
TEST_F(StreamingGpu, ConvergedStreamEqualsResidentImage) {
    auto store = sceneStore("phantom", 96, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    for (const auto* tech : {&illumination::eaTechnique(), &illumination::phongTechnique()}) {
        auto fs = settings(*store, 80, 64);
        fs.technique = tech;
        MemoryBudget ledger(48ull << 20);  // outlives the renderers, whose pools hold reservations in it
        render::Renderer resident(ctx()), streamed(ctx());
        resident.setVolume(*store, tf);
        streaming::PoolOptions po;
        po.stream = true;
        po.memory = &ledger;
        streamed.setVolume(*store, tf, po);
        auto a = resident.render(fs);
        std::vector<render::FrameResult> frames;
        auto b = streamed.renderConverged(fs, 16, [&](const render::FrameResult& f) { frames.push_back(f); });
        ASSERT_TRUE(b.converged) << tech->name();
        EXPECT_GE(b.frames, 2u) << "the first frame has only the top level";
        EXPECT_GT(frames[0].feedback.loaded, 0u);
        EXPECT_LE(b.bricksResident, a.bricksResident) << "ray-guided: no more than the rays entered";
        EXPECT_EQ(a.rgba, b.rgba) << tech->name() << ": streamed and resident images differ";
        EXPECT_LE(ledger.peak(), 48ull << 20);
        // Every frame was complete: the first (top level only) already covers
        // the volume's silhouette.
        size_t covered0 = 0, covered = 0;
        for (size_t i = 0; i < b.rgba.size(); i += 4) {
            covered0 += frames[0].rgba[i + 3] > 0;
            covered += b.rgba[i + 3] > 0;
        }
        EXPECT_GE(double(covered0), 0.9 * double(covered)) << "the coarse first frame covers the image";
        streamed.pool().checkInvariants();
    }
}

// A store of one level has no coarser stand-ins to start from: the rays ask
// for the visible bricks they find empty, and the stream converges to the
// resident image (it once converged on an empty frame, nothing requested).
TEST_F(StreamingGpu, AStoreOfOneLevelStreamsToo) {
    auto store = sceneStore("phantom", 32, 32);
    ASSERT_EQ(store->info().levels.size(), 1u);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    auto fs = settings(*store, 48, 40);
    MemoryBudget ledger(16ull << 20);
    render::Renderer resident(ctx()), streamed(ctx());
    resident.setVolume(*store, tf);
    streaming::PoolOptions po;
    po.stream = true;
    po.memory = &ledger;
    streamed.setVolume(*store, tf, po);
    const auto a = resident.render(fs);
    const auto b = streamed.renderConverged(fs, 8);
    ASSERT_TRUE(b.converged);
    EXPECT_EQ(b.frames, 2u) << "one frame asks, the next renders";
    EXPECT_GT(a.samplesTotal, 0u);
    EXPECT_EQ(a.rgba, b.rgba) << "streamed and resident images differ";
}

// A small atlas and a camera flying through the volume: bricks come and go,
// the page table stays consistent, every frame renders, nothing exceeds the
// ledger.
TEST_F(StreamingGpu, ReplacementKeepsPageTableConsistentInsideTheVolume) {
    auto store = sceneStore("phantom", 128, 16);
    auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    MemoryBudget ledger(40ull << 20);
    streaming::PoolOptions po;
    po.stream = true;
    po.memory = &ledger;
    po.budgetBytes = 512ull << 10;  // 89 slots of 18^3 u8; the phantom has ~480 visible 16^3 bricks
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    auto fs = settings(*store, 64, 64);
    fs.camera.vfovDegrees = 60;
    auto g = render::geometryOf(store->info());
    const glm::dvec3 c = 0.5 * (g.boxMin + g.boxMax);
    uint64_t evictions = 0;
    for (int i = 0; i < 4; ++i) {
        // From outside to the centre, looking along +x, -z, ...
        fs.camera.eye = c + glm::dvec3(0, 0, 1) * (g.boxMax.z - c.z) * (1.5 - 0.5 * i);
        fs.camera.target = c + glm::dvec3(i % 2 ? 40 : -40, 0, -60);
        auto f = r.renderConverged(fs, 8);
        r.pool().checkInvariants();
        const auto& sel = r.pool().selection();
        std::printf("[ figures ] view %d: %u frames, converged %d, %zu bricks selected, %u resident, %llu evictions\n", i,
                    f.frames, int(f.converged), sel.bricks.size(), r.pool().pool().resident(),
                    (unsigned long long)r.pool().totals().evictions);
        EXPECT_TRUE(f.converged) << "the selection fits the atlas, so every view converges";
        evictions += r.pool().totals().evictions;
        bool finite = std::all_of(f.rgba.begin(), f.rgba.end(), [](float v) { return std::isfinite(v); });
        EXPECT_TRUE(finite);
    }
    EXPECT_LE(ledger.peak(), 40ull << 20);
    EXPECT_LE(ledger.peakByOwner().at("device atlas"), 512ull << 10);
    EXPECT_GT(r.pool().totals().evictions, 0u) << "the atlas is smaller than the visible bricks: some were replaced";
    EXPECT_NE(r.pool().dumpJson().find("\"pool\""), std::string::npos);
}

// Must show 5: a corrupted store renders, the corrupt bricks are reported and
// their regions come from the coarser level.
// A corrupt level-0 brick is reported and its region renders from its
// level-1 parent: the page entries it covers point to that parent's slot, and
// the image stays within the documented error of the intact store's
// (docs/streaming.md: relative RMSE 0.033 measured; allowed 0.04, a 20%
// margin for other compilers and LLVM versions).
TEST_F(StreamingGpu, CorruptBricksRenderFromTheCoarserLevel) {
    auto good = sceneStore("cloud", 64, 16);
    const std::string path = good->path();
    auto bad = corruptCopy(path, path + ".bad.vdb");
    // The corrupt bricks, found by reading every stored brick of every level.
    std::vector<std::vector<sparse::BrickKey>> corrupt(bad->info().levels.size());
    std::vector<std::byte> buf(bad->info().brickBytes());
    for (uint32_t l = 0; l < bad->info().levels.size(); ++l)
        for (const auto& k : bad->storedBricks(l)) try {
                bad->read(k, buf);
            } catch (const CorruptBrick&) {
                corrupt[l].push_back(k);
            }
    auto isCorrupt = [&](const sparse::BrickKey& k) {
        return std::find(corrupt[k.level].begin(), corrupt[k.level].end(), k) != corrupt[k.level].end();
    };
    ASSERT_FALSE(corrupt[0].empty()) << "the flipped bytes hit level-0 bricks";
    auto tf = render::TransferFunction::preset("ct-soft", good->info().valueRange);
    auto fs = settings(*good, 64, 64);
    for (bool stream : {false, true}) {
        SCOPED_TRACE(stream ? "streaming" : "resident");
        streaming::PoolOptions po;
        po.stream = stream;
        render::Renderer a(ctx()), b(ctx());
        a.setVolume(*good, tf);
        b.setVolume(*bad, tf, po);
        auto ia = a.render(fs);
        auto ib = b.renderConverged(fs, 16);
        EXPECT_GT(b.pool().totals().corrupt, 0u);
        EXPECT_FALSE(b.pool().corruptReports().empty());
        const auto& pool = b.pool().pool();
        const auto& pd = pool.pageDims();
        uint32_t checked = 0;
        for (const auto& k : corrupt[0]) {
            const size_t i = pool.pageIndex(k.x, k.y, k.z);
            const sparse::BrickKey parent{1, k.x / 2, k.y / 2, k.z / 2};
            ASSERT_LT(i, size_t(pd[0]) * pd[1] * pd[2]);
            const auto nr = streaming::neighbourhoodRange(*good, k);
            if (!(tf.maxOpacity(nr[0], nr[1]) > 0)) continue;  // transparent: never loaded, nothing stands in
            auto r = pool.residentKey(i);
            ASSERT_TRUE(r.has_value()) << "level-0 brick " << k.x << "," << k.y << "," << k.z << ": no page entry";
            if (isCorrupt(parent)) continue;
            EXPECT_EQ(*r, parent) << "level-0 brick " << k.x << "," << k.y << "," << k.z << " renders from level "
                                  << r->level << " brick " << r->x << "," << r->y << "," << r->z;
            ++checked;
        }
        EXPECT_GT(checked, 0u) << "some corrupt level-0 brick with an intact parent is in view";
        std::vector<double> ref(ia.rgba.begin(), ia.rgba.end());
        auto e = reference::compare(ib.rgba, ref);
        std::printf("[ figures ] corrupt store (stream %d): %zu corrupt level-0 bricks, %u checked at level 1, "
                    "relative RMSE %.3g against the intact one\n",
                    int(stream), corrupt[0].size(), checked, e.worstRelativeRmse());
        EXPECT_TRUE(e.finite);
        EXPECT_LT(e.worstRelativeRmse(), 0.04) << "level 1 stands in: documented 0.033";
        EXPECT_GT(e.worstRelativeRmse(), 0) << "the corrupt bricks change the image";
        b.pool().checkInvariants();
    }
}

}  // namespace
}  // namespace svi::test
