// Store read throughput by brick size: how fast Store::read decodes bricks
// of a generated sparse scene, in bricks/s and decoded MB/s. Part of the
// brick-size decision (docs/store-format.md): small bricks skip more empty
// space but cost more per byte to fetch.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "sparse/scenes.h"
#include "sparse/store.h"

using namespace svi::sparse;

namespace {
std::string storeFor(uint32_t brick) {
    const auto path = std::filesystem::temp_directory_path() / ("svi-bench-sparse384-b" + std::to_string(brick) + ".vdb");
    if (!std::filesystem::exists(path)) {
        auto src = makeScene("sparse", 384);
        WriteOptions wo;
        wo.brickSize = brick;
        writeStore(*src, path.string(), wo);
    }
    return path.string();
}
}  // namespace

static void BM_ReadAllLevel0Bricks(benchmark::State& state) {
    const uint32_t brick = uint32_t(state.range(0));
    const std::string path = storeFor(brick);
    uint64_t bricks = 0, bytes = 0;
    for (auto _ : state) {
        // A fresh open each iteration: the reader's chunk cache starts cold,
        // as it does for a renderer that streams.
        auto store = Store::open(path);
        std::vector<std::byte> buf(store->info().brickBytes());
        for (const auto& k : store->storedBricks(0)) {
            store->read(k, buf);
            benchmark::DoNotOptimize(buf.data());
            ++bricks;
            bytes += buf.size();
        }
    }
    state.counters["bricks/s"] = benchmark::Counter(double(bricks), benchmark::Counter::kIsRate);
    state.counters["MB/s"] = benchmark::Counter(double(bytes) / 1e6, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReadAllLevel0Bricks)->Arg(16)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
