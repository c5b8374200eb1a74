// Issue 4, must show 1 (opt-in, label heavy: generating the store takes
// about 10 minutes on two cores and 2 GB of disk): a 2048^3 u8 store (8 GiB
// at level 0, 16x the budget) renders under --memory 512M to a complete
// image; the ledger stays under the budget and the peak resident set under
// budget + the stated fixed overhead (docs/streaming.md: about 110 MiB
// measured; asserted with the 150 MiB).
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace svi::test {
namespace {

constexpr uint64_t kBudget = 512ull << 20;
constexpr uint64_t kFixedOverhead = 150ull << 20;

TEST(HeavyMustShow, Phantom2048At512MiB) {
    namespace fs = std::filesystem;
    // Kept in the build's test folder between runs (remade when older than svi).
    const fs::path store = fs::path(SVI_FIXTURE_DIR) / "heavy-fixture-phantom-2048.vdb";
    std::error_code ec;
    if (!fs::exists(store) || fs::last_write_time(store, ec) < fs::last_write_time(SVI_BINARY, ec)) {
        auto g = runSvi({"generate", "phantom", store.string(), "--size", "2048", "--memory", "1G"});
        ASSERT_EQ(g.exitCode, 0) << g.output;
    }
    ScratchDir dir;
    auto r = runSvi({"render", store.string(), "-o", dir.file("o.png"), "--size", "256x256", "--tf", "ct-soft",
                     "--technique", "ea", "--memory", "512M", "--stats", dir.file("s.json")});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    auto j = nlohmann::json::parse(readFile(dir.file("s.json")));
    std::printf("[ figures ] 2048^3 at 512M: %d frames, first image %.1f s, converged %.1f s, ledger peak %.1f MiB, "
                "peak RSS %.1f MiB, quality %s\n",
                int(j["frames"]), double(j["first_frame_seconds"]), double(j["total_seconds"]),
                double(j["memory"]["peak_accounted_bytes"]) / 1048576.0, r.peakRssBytes / 1048576.0,
                j["quality"]["fraction_of_visible_regions_per_level"].dump().c_str());
    EXPECT_TRUE(bool(j["converged"])) << r.output;
    // Measured, not the ledger's own peak (which cannot pass its limit).
    EXPECT_LE(uint64_t(j["memory"]["allocated"]["device_peak_bytes"]), kBudget);
    EXPECT_LE(r.peakRssBytes, kBudget + kFixedOverhead);
    EXPECT_FALSE(bool(j["quality"]["full_quality"])) << "8 GiB of data cannot be full quality in 512 MiB";
}

}  // namespace
}  // namespace svi::test
