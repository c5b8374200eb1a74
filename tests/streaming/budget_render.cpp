// Memory-budget regression tests (label budget): `svi render --memory` as a
// child process on generated stores larger than the budget, from outside and
// from inside the volume. The ledger cannot exceed its limit by
// construction, so its peak (from --stats) is only reported; each asserts
// what was really allocated against the ledger's owners (checkAllocations)
// and the child's measured peak resident set (getrusage of that child):
// above the fixed overhead of the same command on a tiny store (Vulkan,
// lavapipe and its JIT, the binary), it grows by no more than the budget.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "gpu/buffer.h"
#include "render/image_io.h"
#include "sparse/scenes.h"
#include "sparse/store.h"
#include "test_util.h"

namespace svi::test {
namespace {

/// Resident memory no ledger sees beyond the fixed overhead: allocator slack,
/// the CLI's own strings and JSON, OpenVDB's metadata of the open file. A
/// leak of a cache's worth (a few MiB per chunk or brick batch) exceeds it.
constexpr uint64_t kUnaccountedSlack = 16ull << 20;

/// The ledger against what the run really allocated (--stats "allocated"):
/// every vkAllocateMemory is counted under the ledger owner it was meant to
/// be accounted by, and no owner ever held more device memory than the
/// ledger accounted for it; the pass parameters, which no reservation holds,
/// fit the bytes held back for them; everything allocated fits --memory.
void checkAllocations(const nlohmann::json& stats) {
    const auto& m = stats["memory"];
    const auto& alloc = m["allocated"];
    // One ledger on a CPU device; on a GPU the device's owners are in a second.
    nlohmann::json owners = m["peak_accounted_by_owner"];
    if (m.contains("device_peak_accounted_by_owner")) owners.update(m["device_peak_accounted_by_owner"]);
    const uint64_t limit = m["limit_bytes"];
    ASSERT_GT(uint64_t(alloc["device_allocations"]), 0u);
    for (const auto& [owner, peak] : alloc["device_peak_by_owner"].items()) {
        if (owner == gpu::kPassParameters) {
            EXPECT_LE(uint64_t(peak), gpu::kPassParameterBytes) << owner << ": the bytes held back for them";
            continue;
        }
        ASSERT_TRUE(owners.contains(owner)) << "device memory allocated for \"" << owner
                                            << "\", which the ledger never accounted";
        EXPECT_LE(uint64_t(peak), uint64_t(owners[owner]))
            << owner << ": device memory allocated beyond what the ledger accounted";
    }
    EXPECT_LE(uint64_t(alloc["device_peak_bytes"]), limit);
    EXPECT_LE(uint64_t(alloc["store_reader_cache_peak_bytes"]), uint64_t(owners["store reader cache"]))
        << "the store reader held more than the ledger gave it";
    std::printf("[ figures ] vulkan allocations: %llu, peak %.2f MiB; ledger peak %.2f MiB of %.0f MiB\n",
                (unsigned long long)alloc["device_allocations"], double(alloc["device_peak_bytes"]) / 1048576.0,
                double(m["peak_accounted_bytes"]) / 1048576.0, double(limit) / 1048576.0);
}

class Budget : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = new ScratchDir();
        // Mesa keeps compiled shaders on disk: a run that finds its
        // pipelines there skips the compiler's ~20 MiB of peak memory, one
        // that does not pays it. Every run below compiles, so the fixed
        // overhead and the measured runs pay alike whatever the machine's
        // cache holds (the svi children inherit this).
        setenv("MESA_SHADER_CACHE_DISABLE", "true", 1);
        // 320^3 u8: 32 MiB at level 0 (37 MiB with the pyramid), 555 stored
        // bricks; the atlas alone would need 31.7 MiB for the visible ones.
        generate("phantom", 320, "big.vdb");
        generate("phantom", 16, "tiny.vdb");
        // The fixed overhead, measured like every render below.
        auto r = runSvi({"render", dir_->file("tiny.vdb"), "-o", dir_->file("tiny.png"), "--size", "96x96",
                         "--technique", "phong", "--memory", "8M"});
        ASSERT_EQ(r.exitCode, 0) << r.output;
        overhead_ = r.peakRssBytes;
        std::printf("[ figures ] fixed overhead (tiny store, 96x96 phong): peak RSS %.1f MiB\n", overhead_ / 1048576.0);
    }
    static void TearDownTestSuite() { delete dir_; }
    /// Generated once per build (each ctest process runs one test): kept in
    /// the build's test folder, wherever the binary is run from, and remade
    /// when older than the svi binary. The writer renames a finished file
    /// into place, so parallel tests that both generate it race harmlessly.
    static void generate(const std::string& scene, int size, const std::string& name) {
        namespace fs = std::filesystem;
        const fs::path p = fs::path(SVI_FIXTURE_DIR) / ("budget-fixture-" + name);
        std::error_code ec;
        if (!fs::exists(p) || fs::last_write_time(p, ec) < fs::last_write_time(SVI_BINARY, ec)) {
            auto r = runSvi({"generate", scene, p.string(), "--size", std::to_string(size)});
            ASSERT_EQ(r.exitCode, 0) << r.output;
        }
        fs::copy_file(p, dir_->file(name), fs::copy_options::overwrite_existing);
    }

    /// Renders big.vdb under `budget` MiB with extra arguments; returns the stats.
    nlohmann::json render(uint64_t budgetMiB, const std::vector<std::string>& extra, uint64_t* rss = nullptr) {
        std::vector<std::string> args = {"render", dir_->file("big.vdb"), "-o", dir_->file("o.png"), "--size", "96x96",
                                         "--tf", "ct-soft", "--memory", std::to_string(budgetMiB) + "M", "--stats",
                                         dir_->file("s.json")};
        args.insert(args.end(), extra.begin(), extra.end());
        auto r = runSvi(args);
        EXPECT_EQ(r.exitCode, 0) << r.output;
        if (r.exitCode != 0) return {};
        auto j = nlohmann::json::parse(readFile(dir_->file("s.json")));
        const uint64_t peak = j["memory"]["peak_accounted_bytes"];
        std::printf("[ figures ] --memory %lluM %s: ledger peak %.1f MiB, peak RSS %.1f MiB (overhead %.1f), level %d, "
                    "%d frames, converged %d\n",
                    (unsigned long long)budgetMiB, extra.empty() ? "" : extra[1].c_str(), peak / 1048576.0,
                    r.peakRssBytes / 1048576.0, overhead_ / 1048576.0, int(j["level"]), int(j["frames"]),
                    int(bool(j["converged"])));
        EXPECT_GT(peak, 0u);
        checkAllocations(j);
        EXPECT_LE(r.peakRssBytes, overhead_ + (budgetMiB << 20) + kUnaccountedSlack)
            << "resident memory above the fixed overhead stays within the budget";
        EXPECT_TRUE(bool(j["converged"])) << r.output;
        if (rss) *rss = r.peakRssBytes;
        return j;
    }

    /// A technique's command on huge.vdb (512^3, 128 MiB at level 0: 16
    /// times --memory 8M, which `options` give) and on tiny.vdb, whose peak
    /// resident set is that technique's fixed overhead; the stats of the big one.
    struct SixteenTimes {
        uint64_t overhead = 0;
        CommandResult run;
        nlohmann::json stats;
    };
    SixteenTimes sixteenTimesTheBudget(const std::vector<std::string>& options, const std::string& name) {
        generate("phantom", 512, "huge.vdb");
        auto run = [&](const std::string& store) {
            std::vector<std::string> args = {"render", dir_->file(store), "-o", dir_->file(name + ".png"), "--stats",
                                             dir_->file(name + ".json")};
            args.insert(args.end(), options.begin(), options.end());
            auto r = runSvi(args);
            EXPECT_EQ(r.exitCode, 0) << r.output;
            return r;
        };
        SixteenTimes out;
        out.overhead = run("tiny.vdb").peakRssBytes;
        out.run = run("huge.vdb");
        if (out.run.exitCode == 0) {
            out.stats = nlohmann::json::parse(readFile(dir_->file(name + ".json")));
            checkAllocations(out.stats);
        }
        return out;
    }

    static ScratchDir* dir_;
    static uint64_t overhead_;
};
ScratchDir* Budget::dir_ = nullptr;
uint64_t Budget::overhead_ = 0;

// 320^3 is centred at (159.5, 159.5, 159.5) with unit spacing.
TEST_F(Budget, OutsideAt32And64MiB) {
    auto a = render(32, {"--eye", "700,500,900"});
    auto b = render(64, {"--eye", "700,500,900"});
    if (a.is_null() || b.is_null()) return;
    const auto& qa = a["quality"];
    const auto& qb = b["quality"];
    EXPECT_TRUE(bool(qb["full_quality"])) << "64 MiB holds the level-0 bricks: " << qb.dump();
    EXPECT_FALSE(bool(qa["full_quality"])) << "32 MiB does not, and says so: " << qa.dump();
    EXPECT_TRUE(bool(qa["limited_by_budget"]));
    const double fa = qa["fraction_of_visible_regions_per_level"].value("0", 0.0);
    EXPECT_GT(fa, 0.3) << "but renders much of it at level 0";
    EXPECT_LT(fa, 1.0);
}

TEST_F(Budget, InsideTheVolume) {
    for (const char* eye : {"159,159,159", "60,200,100"}) {
        auto j = render(32, {"--eye", eye, "--target", "300,150,250", "--fov", "70"});
        if (j.is_null()) return;
        EXPECT_GT(uint64_t(j["bricks_loaded"]), 0u) << eye;
    }
}

// --max-loads spreads the loading over frames; every frame is complete and
// the last one is converged.
TEST_F(Budget, LoadsSpreadOverFramesStillConverge) {
    auto j = render(32, {"--eye", "700,500,900", "--max-loads", "100"});
    if (j.is_null()) return;
    EXPECT_GE(int(j["frames"]), 5) << "about 500 bricks at 100 a frame";
    EXPECT_LE(double(j["first_frame_seconds"]), double(j["total_seconds"]));
}

TEST_F(Budget, SmallAtlasEvictsAndStaysWithinBoth) {
    // The atlas capped below the working set of level 1: bricks are replaced.
    auto j = render(48, {"--device-memory", "3M", "--eye", "159,159,159", "--target", "300,150,250", "--fov", "90",
                         "--dump-cache", dir_->file("cache.json")});
    if (j.is_null()) return;
    EXPECT_LE(uint64_t(j["memory"]["allocated"]["device_peak_by_owner"]["device atlas"]), 3ull << 20)
        << "the atlas really allocated within --device-memory";
    // --dump-cache: pool slots, host cache LRU, reader cache and ledger.
    auto d = nlohmann::json::parse(readFile(dir_->file("cache.json")));
    EXPECT_LE(uint64_t(d["pool"]["resident"]), uint64_t(d["pool"]["capacity"]));
    EXPECT_EQ(d["pool"]["slots"].size(), size_t(d["pool"]["resident"]));
    EXPECT_LE(uint64_t(d["readerCache"]["bytes"]), uint64_t(d["readerCache"]["limitBytes"]));
    EXPECT_EQ(uint64_t(d["ledger"]["peak"]), uint64_t(j["memory"]["peak_accounted_bytes"])) << "the dump's ledger is the run's";
}

// Must show 2 through the command: a budget holding the working set gives
// the image of the fully resident pool (no --memory), bit for bit.
// The same for phong with its gradients from the voxels and for lao: their
// caches follow the streamed pool's arrivals, and a slot is computed again
// when a neighbour its values read arrives. The gradient cache's 8 bytes per
// slot voxel beside the atlas's 2 make phong's working set 389 MiB, lao's
// is 183 MiB (96M gives them a coarser pool: another image).
TEST_F(Budget, StreamedEqualsResidentWhenTheBudgetHoldsIt) {
    for (const std::vector<std::string>& technique :
         {std::vector<std::string>{"--technique", "ea", "--memory", "96M"},
          {"--technique", "phong", "--phong-gradient", "voxel", "--memory", "400M"},
          {"--technique", "lao", "--ao-directions", "4", "--memory", "400M"}}) {
        std::vector<std::string> common = {"--size", "64x64", "--tf", "ct-soft", "--eye", "700,500,900"};
        common.insert(common.end(), technique.begin(), technique.end() - 2);
        auto run = [&](const std::string& out, std::vector<std::string> extra) {
            std::vector<std::string> args = {"render", dir_->file("big.vdb"), "-o", dir_->file(out)};
            args.insert(args.end(), common.begin(), common.end());
            args.insert(args.end(), extra.begin(), extra.end());
            auto r = runSvi(args);
            EXPECT_EQ(r.exitCode, 0) << r.output;
            return r;
        };
        run("resident.exr", {});
        auto s = run("streamed.exr", {technique.end() - 2, technique.end()});
        EXPECT_NE(s.output.find("converged"), std::string::npos) << s.output;
        // Same pixels: compare the decoded images (headers differ in timings).
        uint32_t w1 = 0, h1 = 0, w2 = 0, h2 = 0;
        auto a = render::readExr(dir_->file("resident.exr"), w1, h1);
        auto b = render::readExr(dir_->file("streamed.exr"), w2, h2);
        ASSERT_EQ(w1, w2);
        ASSERT_EQ(h1, h2);
        ASSERT_EQ(a.size(), b.size());
        size_t differ = 0;
        double largest = 0;
        for (size_t i = 0; i < a.size(); ++i)
            if (a[i] != b[i]) ++differ, largest = std::max(largest, double(std::abs(a[i] - b[i])));
        EXPECT_EQ(differ, 0u) << technique[1] << ": streamed and resident images differ in " << differ
                              << " values, by up to " << largest;
    }
}

// sh streams like every technique: a 512^3 store (128 MiB at level 0) under
// --memory 8M, 16 times the budget, its two coefficient caches and their
// update staging in the ledger. The fixed overhead is sh's own (its two
// pipelines' JIT code) on the tiny store.
TEST_F(Budget, ShRendersAStoreSixteenTimesTheBudget) {
    const auto [overhead, r, j] = sixteenTimesTheBudget(
        {"--size", "96x96", "--tf", "ct-soft", "--technique", "sh", "--memory", "8M", "--stream"}, "sh");
    if (r.exitCode != 0) return;
    const auto& owners = j["memory"]["peak_accounted_by_owner"];
    const uint64_t peak = j["memory"]["peak_accounted_bytes"];
    std::printf("[ figures ] sh, 512^3 store under --memory 8M: ledger peak %.1f MiB (caches %.1f + %.1f MiB), peak RSS "
                "%.1f MiB (sh overhead %.1f), %d frames, converged %d\n",
                peak / 1048576.0, double(owners["sh local cache"]) / 1048576.0, double(owners["sh global cache"]) / 1048576.0,
                r.peakRssBytes / 1048576.0, overhead / 1048576.0, int(j["frames"]), int(bool(j["converged"])));
    EXPECT_GT(uint64_t(owners["sh local cache"]), 0u);
    EXPECT_GT(uint64_t(owners["sh global cache"]), 0u);
    EXPECT_LE(r.peakRssBytes, overhead + (8ull << 20) + kUnaccountedSlack);
    EXPECT_TRUE(bool(j["converged"])) << r.output;
}

// path streams too: the same 512^3 store under --memory 8M, 16 times the
// budget, path-traced to a target noise. The frames stream the bricks the
// paths enter until the pool converges; the batches that reach the target
// are then all rendered on the converged pool, and how far the first frame
// (on the resident ancestors) was from their mean is reported. The fixed
// overhead is path's own, on the tiny store.
// lao and pwi on the same store under --memory 8M: their caches are in the
// ledger and each update's staging shrinks its batches to what the ledger
// has left (pwi's second cache found 1.1 MiB where a full batch needed 1.2).
// Their caches go to a cache file (--cache), which a second run reads in
// place of every update pass: the same image, within the same budget.
TEST_F(Budget, LaoAndPwiRenderAStoreSixteenTimesTheBudget) {
    // pwi streams through its light sweep (no update batches on the pool),
    // along a directional light (the default) or outwards from a point light.
    const std::pair<std::string, std::vector<std::string>> cases[] = {
        {"lao", {"--technique", "lao"}},
        {"pwi", {"--technique", "pwi"}},
        {"pwi-point", {"--technique", "pwi", "--light", "point:256,700,256"}}};
    for (const auto& [t, technique] : cases) {
        const std::string cacheFile = dir_->file(t + ".svicache");
        std::filesystem::remove(cacheFile);
        std::vector<std::string> options = {"--size",   "96x96", "--tf",     "ct-soft", "--memory",
                                            "8M",       "--stream", "--cache", cacheFile};
        options.insert(options.end(), technique.begin(), technique.end());
        const auto [overhead, r, j] = sixteenTimesTheBudget(options, t);
        if (r.exitCode != 0) continue;
        const auto& owners = j["memory"]["peak_accounted_by_owner"];
        const uint64_t peak = j["memory"]["peak_accounted_bytes"];
        // pwi streams through its light sweep: no segment cache on the pool.
        const uint64_t cache = t == "lao" ? uint64_t(owners["lao cache"])
                                          : owners.value("pwi segment cache", uint64_t(0)) + uint64_t(owners["pwi light cache"]);
        std::printf("[ figures ] %s, 512^3 store under --memory 8M: ledger peak %.1f MiB (caches %.1f MiB, %d bricks), "
                    "peak RSS %.1f MiB (%s overhead %.1f), %d frames, converged %d\n",
                    t.c_str(), peak / 1048576.0, cache / 1048576.0, int(j["cache"]["bricks"]), r.peakRssBytes / 1048576.0,
                    t.c_str(), overhead / 1048576.0, int(j["frames"]), int(bool(j["converged"])));
        EXPECT_GT(cache, 0u) << t;
        EXPECT_LE(r.peakRssBytes, overhead + (8ull << 20) + kUnaccountedSlack) << t;
        EXPECT_TRUE(bool(j["converged"])) << t << ": " << r.output;

        // Again, from the cache file (the tiny store's caches, written there first, were replaced: another store).
        const std::string firstImage = readFile(dir_->file(t + ".png"));
        std::vector<std::string> args = {"render", dir_->file("huge.vdb"), "-o", dir_->file(t + ".png"), "--stats",
                                         dir_->file(t + ".json")};
        args.insert(args.end(), options.begin(), options.end());
        const auto again = runSvi(args);
        ASSERT_EQ(again.exitCode, 0) << again.output;
        const auto j2 = nlohmann::json::parse(readFile(dir_->file(t + ".json")));
        checkAllocations(j2);
        const auto& figures = j2["cache"]["figures"];
        std::printf("[ figures ] %s, the same from its cache file (%.1f MiB): %d bricks loaded, %d computed, update %.3f s "
                    "(was %.3f s), peak RSS %.1f MiB\n",
                    t.c_str(), std::filesystem::file_size(cacheFile) / 1048576.0, int(figures["bricks_loaded"]),
                    int(figures["bricks_computed"]), double(j2["cache"]["update_seconds"]),
                    double(j["cache"]["update_seconds"]), again.peakRssBytes / 1048576.0);
        EXPECT_GT(int(figures["bricks_loaded"]), 0) << t;
        EXPECT_EQ(int(figures["bricks_computed"]), 0) << t << ": no update pass";
        EXPECT_EQ(readFile(dir_->file(t + ".png")), firstImage) << t;
        EXPECT_LE(again.peakRssBytes, overhead + (8ull << 20) + kUnaccountedSlack) << t;
        EXPECT_TRUE(bool(j2["converged"])) << t;
    }
}

TEST_F(Budget, PathTracesAStoreSixteenTimesTheBudgetToItsTargetNoise) {
    const auto [overhead, r, j] = sixteenTimesTheBudget({"--size", "64x64", "--tf", "ct-soft", "--technique", "path",
                                                         "--memory", "8M", "--stream", "--spp", "8", "--target-error",
                                                         "0.1"},
                                                        "path");
    if (r.exitCode != 0) return;
    const auto& p = j["quality"]["progressive"];
    const uint64_t peak = j["memory"]["peak_accounted_bytes"];
    std::printf("[ figures ] path, 512^3 store under --memory 8M: ledger peak %.1f MiB (majorants %.2f MiB), peak RSS "
                "%.1f MiB (path overhead %.1f), %d frames, converged %d, %d spp to %.3f; first frame against the "
                "mean: relative RMSE %.3f, sum ratio %.4f\n",
                peak / 1048576.0, double(j["memory"]["peak_accounted_by_owner"]["path majorants"]) / 1048576.0,
                r.peakRssBytes / 1048576.0, overhead / 1048576.0, int(j["frames"]), int(bool(j["converged"])),
                int(p["spp"]), double(p["estimated_error"]), double(p["first_frame_relative_rmse"]),
                double(p["first_frame_sum_ratio"]));
    EXPECT_LE(r.peakRssBytes, overhead + (8ull << 20) + kUnaccountedSlack);
    EXPECT_TRUE(bool(j["converged"])) << r.output;
    EXPECT_TRUE(bool(p["reached"])) << r.output;
    EXPECT_LE(double(p["estimated_error"]), 0.1);
    EXPECT_GT(int(j["frames"]), 1) << "the store streamed in over frames";
}

TEST_F(Budget, TooSmallForTheFrameIsBadInputNamingMemory) {
    auto r = runSvi({"render", dir_->file("big.vdb"), "-o", dir_->file("o.png"), "--size", "2048x2048",
                     "--memory", "4M"});
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_NE(r.output.find("--memory"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace svi::test
