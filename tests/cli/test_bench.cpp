// `svi bench` end to end on a scene small enough for the default run: its
// JSON holds every run with both distances, and its charts are written; bad
// options exit 2 naming the option, before any work.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "render/image_io.h"
#include "test_util.h"

namespace svi {
namespace {

TEST(BenchCommand, WritesEveryRunAndTheCharts) {
    test::ScratchDir dir;
    const std::string out = dir.file("bench");
    auto r = test::runSvi({"bench", "-o", out, "--scenes", "phantom", "--techniques", "ea,pwi", "--scene-size", "16",
                           "--size", "24x24", "--reference-spp", "16"});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    std::ifstream is(out + "/bench.json");
    const auto j = nlohmann::json::parse(is);
    EXPECT_FALSE(j["machine"].get<std::string>().empty());
    EXPECT_FALSE(j["device"].get<std::string>().empty());
    EXPECT_FALSE(j["commit"].get<std::string>().empty());
    ASSERT_EQ(j["scenes"].size(), 1u);
    const auto& s = j["scenes"][0];
    EXPECT_EQ(s["name"], "phantom");
    EXPECT_GT(s["lit_reference"]["noise_relative_rmse"].get<double>(), 0);
    EXPECT_TRUE(s["own_references"].contains("ea"));
    EXPECT_TRUE(s["own_references"].contains("pwi"));
    size_t ea = 0, pwi = 0;
    for (const auto& run : s["runs"]) {
        (run["technique"] == "ea" ? ea : pwi)++;
        EXPECT_GT(run["image_seconds"].get<double>(), 0) << run.dump();
        EXPECT_GT(run["accounted_bytes"].get<double>(), 0) << run.dump();
        for (const char* which : {"lit", "own"}) {
            EXPECT_GE(run["error"][which]["relative_rmse"].get<double>(), 0) << run.dump();
            EXPECT_LE(run["error"][which]["ssim"].get<double>(), 1.0) << run.dump();
        }
        if (run["technique"] == "pwi") {
            EXPECT_GT(run["update_seconds"].get<double>(), 0) << run.dump();
        }
    }
    EXPECT_GE(ea, 5u);
    EXPECT_GE(pwi, 5u);
    // The finest ea step is closest to ea's own reference (step 1/32).
    double coarse = 0, fine = 0;
    for (const auto& run : s["runs"]) {
        if (run["setting"] == "step 4") coarse = run["error"]["own"]["relative_rmse"];
        if (run["setting"] == "step 0.25") fine = run["error"]["own"]["relative_rmse"];
    }
    EXPECT_LT(fine, coarse);
    for (const char* f : {"phantom-lit.png", "phantom-own.png", "phantom-reference.png"})
        EXPECT_TRUE(std::filesystem::exists(out + "/" + f)) << f;
}

// Each case: `command` with its arguments exits 2 naming the field, and
// writes nothing to `never`.
using Cases = std::vector<std::pair<std::vector<std::string>, std::string>>;
void expectRefused(const std::vector<std::string>& command, const std::string& never, const Cases& cases) {
    for (const auto& [args, field] : cases) {
        std::vector<std::string> a = command;
        a.insert(a.end(), args.begin(), args.end());
        auto r = test::runSvi(a);
        EXPECT_EQ(r.exitCode, 2) << field << "\n" << r.output;
        EXPECT_NE(r.output.find(field), std::string::npos) << r.output;
        EXPECT_FALSE(std::filesystem::exists(never)) << "nothing written for bad input";
    }
}

TEST(BenchCommand, BadOptionsExitTwoNamingThem) {
    test::ScratchDir dir;
    expectRefused({"bench", "-o", dir.file("never")}, dir.file("never"), {
             {{"--scenes", "nowhere"}, "--scenes"},
             {{"--techniques", "raytrace"}, "--techniques"},
             {{"--size", "10x"}, "--size"},
             {{"--reference-spp", "3"}, "--reference-spp"},
             {{"--scene-size", "4"}, "--scene-size"},
             {{"--scenes", "engine"}, "--scenes"},  // a data set without --data
         });
}

TEST(RenderQualityAuto, BadOptionsExitTwoNamingThem) {
    test::ScratchDir dir;
    expectRefused({"render", "--scene-size", "16", "-o", dir.file("never.png")}, dir.file("never.png"), {
             {{"--quality", "auto"}, "--error"},
             {{"--quality", "best"}, "--quality"},
             {{"--error", "0.1"}, "--error"},
             {{"--quality", "auto", "--error", "1.5"}, "--error"},
             {{"--quality", "auto", "--time", "0"}, "--time"},
             {{"--quality", "auto", "--time", "fast"}, "--time"},
             {{"--quality", "auto", "--error", "0.1", "--time", "1"}, "--error"},
             {{"--time", "1"}, "--time"},
             {{"--quality", "auto", "--error", "0.1", "--memory", "64M"}, "--quality"},
         });
}

// A time target end to end: the choice, the fits and the error reached are
// printed and in --stats (the time itself is the benchmark's to measure).
TEST(RenderQualityAuto, ATimeTargetIsChosenAndReported) {
    test::ScratchDir dir;
    auto r = test::runSvi({"render", "--scene-size", "24", "--size", "32x32", "--technique", "lao", "--quality", "auto",
                           "--time", "0.2", "--stats", dir.file("s.json"), "-o", dir.file("a.png")});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("quality auto for time 0.2 s: --ao-directions"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("reached error"), std::string::npos) << r.output;
    std::ifstream is(dir.file("s.json"));
    const auto a = nlohmann::json::parse(is)["quality"]["auto"];
    EXPECT_EQ(a["target_seconds"], 0.2);
    EXPECT_TRUE(a["target_error"].is_null());
    for (const char* k : {"--ao-directions", "--ao-step", "--ao-spacing", "--lod-tolerance"}) EXPECT_TRUE(a["chosen"].contains(k)) << k;
    EXPECT_EQ(a["knobs"].size(), 4u);
    EXPECT_GE(a["reached_error"].get<double>(), 0);
    EXPECT_LT(a["reached_error"].get<double>(), 1);
}

// path --target-error end to end: the progress, the EXR's variance channel
// and header, --stats; bad combinations exit 2 naming the option.
TEST(RenderTargetError, WritesTheMeanAndItsVariance) {
    test::ScratchDir dir;
    auto r = test::runSvi({"render", "--scene-size", "16", "--size", "16x16", "--technique", "path", "--spp", "4",
                           "--target-error", "0.2", "--stats", dir.file("s.json"), "-o", dir.file("a.exr")});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("estimated error"), std::string::npos) << r.output;
    std::ifstream is(dir.file("s.json"));
    const auto p = nlohmann::json::parse(is)["quality"]["progressive"];
    EXPECT_TRUE(p["reached"].get<bool>());
    EXPECT_LE(p["estimated_error"].get<double>(), 0.2);
    const auto variance = render::readExrChannel(dir.file("a.exr"), "variance");
    EXPECT_EQ(variance.size(), 16u * 16u);
    uint32_t w = 0, h = 0;
    std::map<std::string, std::string> attrs;
    render::readExr(dir.file("a.exr"), w, h, &attrs);
    EXPECT_EQ(attrs["svi:spp"], std::to_string(p["spp"].get<uint32_t>()));

    expectRefused({"render", "--scene-size", "16", "-o", dir.file("never.png")}, dir.file("never.png"), {
             {{"--target-error", "0.1"}, "--target-error"},  // ea
             {{"--technique", "path", "--target-error", "0"}, "--target-error"},
             {{"--technique", "path", "--target-error", "0.1", "--spp", "64", "--max-spp", "100"}, "--max-spp"},
             {{"--technique", "path", "--target-error", "0.1", "--quality", "auto", "--error", "0.1"}, "--target-error"},
             {{"--technique", "path", "--target-error", "0.1", "--repeat", "2"}, "--repeat"},
         });
}

// The EXR header's scene in numbers (docs/rendering.md, "The EXR header"):
// what was asked for, read back.
TEST(RenderExrHeader, DescribesTheSceneInNumbers) {
    test::ScratchDir dir;
    auto r = test::runSvi({"render", "--scene-size", "16", "--size", "8x8", "--technique", "path", "--spp", "1",
                           "--eye", "100,50,20", "--target", "8,8,8", "--fov", "40", "--light", "dir:0,-2,0:3",
                           "--phase-g", "0.5", "-o", dir.file("h.exr")});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    uint32_t w = 0, h = 0;
    std::map<std::string, std::string> attrs;
    render::readExr(dir.file("h.exr"), w, h, &attrs);
    EXPECT_EQ(attrs["svi:camera:eye"], "100 50 20");
    EXPECT_EQ(attrs["svi:camera:target"], "8 8 8");
    EXPECT_EQ(attrs["svi:camera:vfovDegrees"], "40");
    EXPECT_EQ(attrs["svi:camera:orthographic"], "0");
    EXPECT_EQ(attrs["svi:lightCount"], "1");
    EXPECT_EQ(attrs["svi:light0:direction"], "0 -1 0") << "unit";
    EXPECT_EQ(attrs["svi:light0:intensity"], "3 3 3");
    EXPECT_EQ(attrs["svi:medium:deltaRef"], "1") << "the built-in scene's spacing";
    EXPECT_EQ(attrs["svi:path:phaseG"], "0.5");
    EXPECT_EQ(attrs["svi:environment"], "uniform") << "path's default";
    // path under the sky: the environment's name is written.
    r = test::runSvi({"render", "--scene-size", "16", "--size", "8x8", "--technique", "path", "--spp", "1", "--env",
                      "sky", "-o", dir.file("s.exr")});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    attrs.clear();
    render::readExr(dir.file("s.exr"), w, h, &attrs);
    EXPECT_EQ(attrs["svi:environment"], "sky");
}

}  // namespace
}  // namespace svi
