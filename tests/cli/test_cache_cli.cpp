// `svi render --cache` and `svi info`'s cache listing: the file beside the
// store is written, reused by the next run, listed, known stale once the
// store is converted again; a damaged one is refused (exit 2, file and field
// named, no image).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace svi {
namespace {

nlohmann::json infoJson(const std::string& store) {
    auto r = test::runSvi({"info", store, "--json"});
    EXPECT_EQ(r.exitCode, 0) << r.output;
    return nlohmann::json::parse(r.output.substr(r.output.find('{')));
}

TEST(CacheCli, TheCacheBesideTheStoreIsWrittenReusedAndListed) {
    test::ScratchDir dir;
    const std::string store = dir.file("p.vdb"), cache = dir.file("p.svicache");
    ASSERT_EQ(test::runSvi({"generate", "phantom", store, "--size", "24"}).exitCode, 0);
    EXPECT_TRUE(infoJson(store)["caches"].is_null()) << "no cache file yet";
    const std::vector<std::string> render = {"render", store, "--technique", "lao", "--size", "24x24", "--cache", "on",
                                             "--ao-directions", "8", "-o"};
    auto args = render;
    args.push_back(dir.file("a.png"));
    auto first = test::runSvi(args);
    ASSERT_EQ(first.exitCode, 0) << first.output;
    EXPECT_TRUE(std::filesystem::exists(cache));
    EXPECT_NE(first.output.find("bricks_computed"), std::string::npos) << first.output;
    EXPECT_EQ(first.output.find(" 0 bricks written"), std::string::npos) << first.output;
    args.back() = dir.file("b.png");
    auto second = test::runSvi(args);
    ASSERT_EQ(second.exitCode, 0) << second.output;
    EXPECT_NE(second.output.find("lao cache: bricks_computed 0"), std::string::npos) << second.output;
    EXPECT_NE(second.output.find(": 0 bricks written"), std::string::npos) << second.output;

    auto j = infoJson(store)["caches"];
    ASSERT_EQ(j["sections"].size(), 1u) << j.dump();
    EXPECT_EQ(j["sections"][0]["name"], "lao cache");
    EXPECT_TRUE(j["sections"][0]["of_this_store"].get<bool>());
    EXPECT_GT(j["sections"][0]["bricks"].get<uint64_t>(), 0u);
    EXPECT_NE(j["sections"][0]["key"].get<std::string>().find("lao radius 4"), std::string::npos) << j.dump();
    auto text = test::runSvi({"info", store});
    EXPECT_NE(text.output.find("of this store"), std::string::npos) << text.output;

    // The store converted again from other data: the listing says so.
    ASSERT_EQ(test::runSvi({"generate", "phantom", store, "--size", "20"}).exitCode, 0);
    EXPECT_FALSE(infoJson(store)["caches"]["sections"][0]["of_this_store"].get<bool>());
}

TEST(CacheCli, ADamagedCacheFileIsRefusedBeforeAnyOutput) {
    test::ScratchDir dir;
    const std::string store = dir.file("p.vdb"), cache = dir.file("elsewhere.svicache"), out = dir.file("o.png");
    ASSERT_EQ(test::runSvi({"generate", "phantom", store, "--size", "16"}).exitCode, 0);
    std::ofstream(cache) << "this is not what svi writes, though it is long enough for both ends";
    auto r = test::runSvi({"render", store, "--technique", "lao", "--size", "8x8", "--cache", cache, "-o", out});
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_NE(r.output.find(cache + ": header"), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(out));

    auto scene = test::runSvi({"render", "--technique", "lao", "--size", "8x8", "--cache", "on", "-o", out});
    EXPECT_EQ(scene.exitCode, 2) << scene.output;
    EXPECT_NE(scene.output.find("--cache"), std::string::npos) << scene.output;
    EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace svi
