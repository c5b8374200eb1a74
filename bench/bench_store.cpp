// Load-path throughput, in bricks/s and decoded MB/s:
//  - Store::read by brick size on a generated sparse scene (part of the
//    brick-size decision, docs/store-format.md: small bricks skip more empty
//    space but cost more per byte to fetch);
//  - Store::read of the 384^3 phantom from a fresh store (every chunk checked
//    and indexed on first use) under the reader-cache bounds a streaming
//    render sets, and from an open store (the decoding of a brick alone);
//  - BrickAssembler::assemble (host cache, loader threads, apron assembly,
//    atlas encoding) over every stored level-0 brick of the phantom, the way
//    DevicePool::load does it: everything prefetched, then assembled in z, y,
//    x order on this thread; in the steady state of a streaming render, on
//    the first load, and with every brick cached (the fill alone).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <filesystem>

#include "sparse/scenes.h"
#include "sparse/store.h"
#include "streaming/atlas_format.h"
#include "streaming/brick_assembler.h"
#include "streaming/host_cache.h"
#include "streaming/memory_budget.h"

using namespace svi::sparse;
using namespace svi::streaming;

namespace {
std::string storeFor(const std::string& scene, uint32_t brick) {
    const auto path = std::filesystem::temp_directory_path() /
                      ("svi-bench-" + scene + "384-b" + std::to_string(brick) + ".vdb");
    if (!std::filesystem::exists(path)) {
        auto src = makeScene(scene, 384);
        WriteOptions wo;
        wo.brickSize = brick;
        writeStore(*src, path.string(), wo);
    }
    return path.string();
}

void rateCounters(benchmark::State& state, uint64_t bricks, uint64_t bytes) {
    state.counters["bricks/s"] = benchmark::Counter(double(bricks), benchmark::Counter::kIsRate);
    state.counters["MB/s"] = benchmark::Counter(double(bytes) / 1e6, benchmark::Counter::kIsRate);
}

/// Reads every stored level-0 brick of a fresh store (cold reader cache, as
/// for a renderer that streams) under a reader-cache bound; 0: the default.
void readAll(benchmark::State& state, const std::string& path, uint64_t cacheLimit) {
    uint64_t bricks = 0, bytes = 0;
    for (auto _ : state) {
        auto store = Store::open(path);
        if (cacheLimit) store->setCacheLimit(cacheLimit);
        std::vector<std::byte> buf(store->info().brickBytes());
        for (const auto& k : store->storedBricks(0)) {
            store->read(k, buf);
            benchmark::DoNotOptimize(buf.data());
            ++bricks;
            bytes += buf.size();
        }
    }
    rateCounters(state, bricks, bytes);
}
}  // namespace

static void BM_ReadAllLevel0Bricks(benchmark::State& state) {
    readAll(state, storeFor("sparse", uint32_t(state.range(0))), 0);
}
BENCHMARK(BM_ReadAllLevel0Bricks)->Arg(16)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond);

// Argument: the reader-cache bound in MiB (12: what a 72 MiB render budget
// gives the reader; 4: the smallest bound the renderer sets).
static void BM_ReadPhantomLevel0(benchmark::State& state) {
    readAll(state, storeFor("phantom", 32), uint64_t(state.range(0)) << 20);
}
BENCHMARK(BM_ReadPhantomLevel0)->Arg(64)->Arg(12)->Arg(4)->Unit(benchmark::kMillisecond);

// One open store read again and again: every chunk already checked and
// indexed, so this is the decoding of a brick alone (what a host-cache miss costs).
static void BM_ReadPhantomLevel0Steady(benchmark::State& state) {
    auto store = Store::open(storeFor("phantom", 32));
    std::vector<std::byte> buf(store->info().brickBytes());
    const auto keys = store->storedBricks(0);
    for (const auto& k : keys) store->read(k, buf);
    uint64_t bricks = 0;
    for (auto _ : state)
        for (const auto& k : keys) {
            store->read(k, buf);
            benchmark::DoNotOptimize(buf.data());
            ++bricks;
        }
    rateCounters(state, bricks, bricks * buf.size());
}
BENCHMARK(BM_ReadPhantomLevel0Steady)->Unit(benchmark::kMillisecond);

namespace {
/// Assembles every stored level-0 brick of `store` into a slot, the way
/// DevicePool::load does: all prefetched first, then assembled in z, y, x order.
uint64_t assembleAll(const Store& store, HostCache& cache, BrickAssembler& assembler, std::vector<uint32_t>& slot) {
    const auto keys = store.storedBricks(0);
    for (const auto& k : keys) cache.prefetch(k);
    for (const auto& k : keys) {
        assembler.assemble(k, slot);
        benchmark::DoNotOptimize(slot.data());
    }
    cache.drain();
    return keys.size();
}

std::vector<uint32_t> slotFor(const Store& store) {
    const size_t E = store.info().brickSize + 2;
    return std::vector<uint32_t>((E * E * E * chooseEncoding(store.info()).bytesPerVoxel() + 3) / 4);
}
}  // namespace

// Steady state of a streaming render: the store, its reader cache and the
// host cache live across iterations (chunks indexed, slot pages resident).
// Arguments: host-cache slots, reader-cache bound in MiB, loader threads.
// 228 slots: what a 72 MiB budget gives the host cache at 384^3, less than
// the two brick layers and a row z, y, x order reuses (the renderer asks for
// 456 when the budget allows), so every brick is read about twice.
static void BM_AssemblePhantomLevel0(benchmark::State& state) {
    auto store = Store::open(storeFor("phantom", 32));
    store->setCacheLimit(uint64_t(state.range(1)) << 20);
    MemoryBudget ledger;
    HostCache cache(*store, ledger, uint64_t(state.range(0) + 1) * store->info().brickBytes(), unsigned(state.range(2)));
    BrickAssembler assembler(cache, chooseEncoding(store->info()));
    auto slot = slotFor(*store);
    assembleAll(*store, cache, assembler, slot);  // warm-up
    const uint64_t loads0 = cache.stats().loads;
    uint64_t bricks = 0;
    for (auto _ : state) bricks += assembleAll(*store, cache, assembler, slot);
    rateCounters(state, bricks, bricks * slot.size() * 4);
    // Store reads per assembled brick: 1 when every brick is decoded once.
    state.counters["reads/brick"] = double(cache.stats().loads - loads0) / double(std::max<uint64_t>(bricks, 1));
}
BENCHMARK(BM_AssemblePhantomLevel0)
    ->Args({228, 12, 1})
    ->Args({228, 12, 0})
    ->Args({456, 12, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The first load of a render: a fresh store (chunks checked and indexed) and
// host cache (1024 slots: every brick read once) each iteration.
// Argument: loader threads.
static void BM_AssembleColdPhantomLevel0(benchmark::State& state) {
    const std::string path = storeFor("phantom", 32);
    uint64_t bricks = 0, bytes = 0;
    for (auto _ : state) {
        auto store = Store::open(path);
        MemoryBudget ledger;
        HostCache cache(*store, ledger, 1025 * store->info().brickBytes(), unsigned(state.range(0)));
        BrickAssembler assembler(cache, chooseEncoding(store->info()));
        auto slot = slotFor(*store);
        const uint64_t n = assembleAll(*store, cache, assembler, slot);
        bricks += n;
        bytes += n * slot.size() * 4;
    }
    rateCounters(state, bricks, bytes);
}
BENCHMARK(BM_AssembleColdPhantomLevel0)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();

// Every brick cached before timing: apron gathering and encoding alone.
static void BM_AssembleCachedPhantomLevel0(benchmark::State& state) {
    auto store = Store::open(storeFor("phantom", 32));
    MemoryBudget ledger;
    HostCache cache(*store, ledger, 1025 * store->info().brickBytes(), 1);
    BrickAssembler assembler(cache, chooseEncoding(store->info()));
    auto slot = slotFor(*store);
    assembleAll(*store, cache, assembler, slot);
    uint64_t bricks = 0;
    for (auto _ : state) bricks += assembleAll(*store, cache, assembler, slot);
    rateCounters(state, bricks, bricks * slot.size() * 4);
}
BENCHMARK(BM_AssembleCachedPhantomLevel0)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
