// svi render with each option's edge values (zero, negative, NaN, inf, huge,
// garbage after a number): refused with exit 2, the option named and no
// output file, or, where the value is valid, a finished image. The table is
// the one in docs/rendering.md, Options.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace svi {
namespace {

struct Case {
    std::vector<std::string> args;  // after `render STORE -o OUT` (and `--size 16x16` unless the case sets it)
    std::string mention;            // refused: the option named in the message; empty: must render
};

// The line of svi's output that reports the bad input: its own
// "svi: error: [FILE: ]--option: ..." or CLI11's "Could not convert: --option = ...".
std::string errorLine(const std::string& out) {
    for (const char* p : {"svi: error: ", "Could not convert: "})
        if (const size_t i = out.find(p); i != std::string::npos) return out.substr(i, out.find('\n', i) - i);
    return {};
}

// Set SVI_TEST_SHOW=1 to print every case with its exit code and message.
class RenderOptions : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = std::make_unique<test::ScratchDir>();
        store_ = dir_->file("p.vdb");
        auto r = test::runSvi({"generate", "phantom", store_, "--size", "16"});
        ASSERT_EQ(r.exitCode, 0) << r.output;
    }
    static void TearDownTestSuite() { dir_.reset(); }

    // Runs `svi render` with `c.args` (the store unless the case starts with
    // "--scene-size") and checks the outcome the case asks for.
    static void check(const Case& c, const std::string& ext = ".png") {
        static int n = 0;
        const std::string out = dir_->file("o" + std::to_string(n++) + ext);
        std::vector<std::string> args = {"render"};
        const bool builtIn = !c.args.empty() && c.args[0] == "--scene-size";
        if (!builtIn) args.push_back(store_);
        args.insert(args.end(), {"-o", out});
        if (std::find(c.args.begin(), c.args.end(), "--size") == c.args.end()) args.insert(args.end(), {"--size", "16x16"});
        args.insert(args.end(), c.args.begin(), c.args.end());
        std::string shown;
        for (size_t i = 1; i < args.size(); ++i) shown += " " + args[i];
        SCOPED_TRACE("svi" + shown);
        const auto r = test::runSvi(args);
        const std::string line = errorLine(r.output);
        if (std::getenv("SVI_TEST_SHOW")) std::printf("svi%s\n  -> %d: %s\n", shown.c_str(), r.exitCode, line.c_str());
        if (c.mention.empty()) {
            EXPECT_EQ(r.exitCode, 0) << r.output;
            EXPECT_TRUE(std::filesystem::exists(out) && std::filesystem::file_size(out) > 0) << r.output;
            EXPECT_EQ(r.output.find("svi render: validation"), std::string::npos) << r.output;
        } else {
            EXPECT_EQ(r.exitCode, 2) << r.output;
            // Named as the field of the message, not just mentioned somewhere.
            EXPECT_TRUE(line.find(c.mention + ":") != std::string::npos ||
                        line.find(c.mention + " =") != std::string::npos)
                << "the message must name " << c.mention << ":\n" << r.output;
            EXPECT_FALSE(std::filesystem::exists(out)) << "a refused render left " << out;
        }
    }

    static std::unique_ptr<test::ScratchDir> dir_;
    static std::string store_;
};
std::unique_ptr<test::ScratchDir> RenderOptions::dir_;
std::string RenderOptions::store_;

TEST_F(RenderOptions, EdgeValuesAreRefusedNamingTheOption) {
    const auto start = std::chrono::steady_clock::now();
    const std::vector<Case> refused = {
        // --size: WxH, 1..16384 per side, digits only
        {{"--size", "0x16"}, "--size"},
        {{"--size", "16x0"}, "--size"},
        {{"--size", "-16x16"}, "--size"},
        {{"--size", "16x-16"}, "--size"},
        {{"--size", "512x512abc"}, "--size"},
        {{"--size", "16385x16"}, "--size"},
        {{"--size", "16x99999999999"}, "--size"},
        {{"--size", "16"}, "--size"},
        {{"--size", "16x16x16"}, "--size"},
        {{"--size", "x16"}, "--size"},
        {{"--size", " 16x16"}, "--size"},
        {{"--size", "1e3x16"}, "--size"},
        // --step: [1/64, 1e6] of delta_ref
        {{"--terminate-below", "1"}, "--terminate-below"},
        {{"--terminate-below", "-0.01"}, "--terminate-below"},
        {{"--terminate-below", "nan"}, "--terminate-below"},
        {{"--step", "0"}, "--step"},
        {{"--step", "-0.5"}, "--step"},
        {{"--step", "nan"}, "--step"},
        {{"--step", "inf"}, "--step"},
        {{"--step", "1e-9"}, "--step"},
        {{"--step", "0.0156"}, "--step"},
        {{"--step", "1e7"}, "--step"},
        {{"--step", "1e999"}, "--step"},
        {{"--step", "0.5abc"}, "--step"},
        {{"--step", ""}, "--step"},
        // --fov: (0, 180) degrees; so narrow that the framed eye is beyond 1e6 radii
        {{"--fov", "0"}, "--fov"},
        {{"--fov", "-30"}, "--fov"},
        {{"--fov", "180"}, "--fov"},
        {{"--fov", "1e9"}, "--fov"},
        {{"--fov", "nan"}, "--fov"},
        {{"--fov", "30deg"}, "--fov"},
        {{"--fov", "1e-300"}, "--fov"},
        {{"--fov", "1e-5"}, "--fov"},
        // --ortho-height: > 0, at most 1e18, when given
        {{"--camera", "orthographic", "--ortho-height", "0"}, "--ortho-height"},
        {{"--camera", "orthographic", "--ortho-height", "-5"}, "--ortho-height"},
        {{"--camera", "orthographic", "--ortho-height", "nan"}, "--ortho-height"},
        {{"--camera", "orthographic", "--ortho-height", "inf"}, "--ortho-height"},
        {{"--camera", "orthographic", "--ortho-height", "1e19"}, "--ortho-height"},
        {{"--camera", "orthographic", "--ortho-height", "2abc"}, "--ortho-height"},
        {{"--ortho-height", "0"}, "--ortho-height"},
        {{"--camera", "fisheye"}, "--camera"},
        // --zoom: [1e-6, 1e6]; the framed eye within 1e6 radii
        {{"--zoom", "0"}, "--zoom"},
        {{"--zoom", "-1.2"}, "--zoom"},
        {{"--zoom", "nan"}, "--zoom"},
        {{"--zoom", "inf"}, "--zoom"},
        {{"--zoom", "1e7"}, "--zoom"},
        {{"--zoom", "1e-7"}, "--zoom"},
        {{"--zoom", "1.2x"}, "--zoom"},
        {{"--zoom", "1e-6"}, "--zoom"},  // in range, but the eye lands 3.9e6 radii away
        // --background: R,G,B, finite, >= 0
        {{"--background", "-1,0,0"}, "--background"},
        {{"--background", "0,0"}, "--background"},
        {{"--background", "0,0,0,0"}, "--background"},
        {{"--background", "nan,0,0"}, "--background"},
        {{"--background", "0,inf,0"}, "--background"},
        {{"--background", "0,,0"}, "--background"},
        {{"--background", "1,0,0abc"}, "--background"},
        {{"--background", ""}, "--background"},
        // --material: ka,kd,ks >= 0, shininess > 0
        {{"--material", "0.25abc"}, "--material"},
        {{"--material", "0.25abc,0.75,0.35,32"}, "--material"},
        {{"--material", "0.25,0.75,0.35"}, "--material"},
        {{"--material", "0.25,0.75,0.35,32,1"}, "--material"},
        {{"--material", "-0.1,0.75,0.35,32"}, "--material"},
        {{"--material", "0.25,0.75,0.35,0"}, "--material"},
        {{"--material", "0.25,0.75,0.35,nan"}, "--material"},
        {{"--material", "0.25,,0.35,32"}, "--material"},
        // --light: dir:X,Y,Z (not zero) or point:X,Y,Z (within 1e18), optional :INTENSITY >= 0
        {{"--light", "dir:1,2"}, "--light"},
        {{"--light", "dir:0,0,0"}, "--light"},
        {{"--light", "point:nan,0,0"}, "--light"},
        {{"--light", "dir:inf,0,0"}, "--light"},
        {{"--light", "dir:1,2,3abc"}, "--light"},
        {{"--light", "dir:1,,3"}, "--light"},
        {{"--light", "dir:1,2,3:"}, "--light"},
        {{"--light", "dir:1,2,3:-1"}, "--light"},
        {{"--light", "dir:1,2,3:nan"}, "--light"},
        {{"--light", "point:1e19,0,0"}, "--light"},
        // area lights: cone half-angle in (0, 90] degrees, sphere radius > 0; sh and path only
        {{"--technique", "sh", "--light", "cone:0,-1,0"}, "--light"},
        {{"--technique", "sh", "--light", "cone:0,-1,0:0"}, "--light"},
        {{"--technique", "sh", "--light", "cone:0,-1,0:90.5"}, "--light"},
        {{"--technique", "sh", "--light", "cone:0,-1,0:nan"}, "--light"},
        {{"--technique", "sh", "--light", "sphere:1,2,3:0"}, "--light"},
        {{"--technique", "sh", "--light", "sphere:1,2,3:1e19"}, "--light"},
        {{"--technique", "sh", "--light", "sphere:1,2,3:1:2:3"}, "--light"},
        {{"--technique", "phong", "--light", "cone:0,-1,0:10"}, "--light"},
        {{"--technique", "pwi", "--light", "sphere:1,2,3:1"}, "--light"},
        {{"--light", "sun:1,1,1"}, "--light"},
        {{"--light", "dir"}, "--light"},
        {{"--light", "dir:0,-1,0", "--light", "dir:1,2"}, "--light"},
        // --eye, --target: X,Y,Z within 1e18; the eye within 1e6 radii
        {{"--eye", "nan,0,0"}, "--eye"},
        {{"--eye", "1,2"}, "--eye"},
        {{"--eye", "1,2,3x"}, "--eye"},
        {{"--eye", "1e19,0,0"}, "--eye"},
        {{"--eye", "1e9,0,0"}, "--eye"},
        {{"--target", "inf,0,0"}, "--target"},
        {{"--target", "0,0"}, "--target"},
        {{"--target", "1e300,0,0"}, "--target"},
        {{"--eye", "1,2,3", "--target", "1,2,3"}, "--target"},
        // --up, --view: X,Y,Z, not zero; up not along the view
        {{"--up", "0,0,0"}, "--up"},
        {{"--up", "nan,1,0"}, "--up"},
        {{"--up", "0,1"}, "--up"},
        {{"--up", "0,1,0abc"}, "--up"},
        {{"--view", "0,1,0"}, "--up"},
        {{"--view", "0,0,0"}, "--view"},
        {{"--view", "nan,0,1"}, "--view"},
        // integers (CLI11 reads them; the names are in its messages too)
        {{"--repeat", "0"}, "--repeat"},
        {{"--repeat", "-1"}, "--repeat"},
        {{"--repeat", "abc"}, "--repeat"},
        {{"--repeat", "1.5"}, "--repeat"},
        {{"--level", "99"}, "--level"},
        {{"--level", "-1"}, "--level"},
        {{"--level", "1x"}, "--level"},
        {{"--max-frames", "0"}, "--max-frames"},
        {{"--max-frames", "abc"}, "--max-frames"},
        {{"--device", "1x"}, "--device"},
        // --memory, --device-memory: sizes, at least one byte
        {{"--memory", "abc"}, "--memory"},
        {{"--memory", "512Mx"}, "--memory"},
        {{"--memory", "nan"}, "--memory"},
        {{"--memory", "0"}, "--memory"},
        {{"--memory", "-1M"}, "--memory"},
        {{"--memory", "0x20M"}, "--memory"},
        {{"--memory", "1e-9"}, "--memory"},
        {{"--memory", "1e30T"}, "--memory"},
        {{"--memory", "1K"}, "--memory"},  // a valid size, far too small for anything
        {{"--device-memory", "0.5"}, "--device-memory"},
        {{"--device-memory", "lots"}, "--device-memory"},
        // lao: --ao-radius (0, 1e4], --ao-offset [0, R), --ao-step [1/64, 1e4],
        // --ao-directions 1..4096 whole, --ao-form volumetric | dirac, --ao-spacing 1|2|4|8 (and below the brick),
        {{"--ao-radius", "0"}, "--ao-radius"},
        {{"--ao-radius", "nan"}, "--ao-radius"},
        {{"--ao-radius", "1e5"}, "--ao-radius"},
        {{"--ao-radius", "4x"}, "--ao-radius"},
        {{"--ao-offset", "-1"}, "--ao-offset"},
        {{"--ao-offset", "4"}, "--ao-offset"},
        {{"--ao-step", "0"}, "--ao-step"},
        {{"--ao-step", "1e-9"}, "--ao-step"},
        {{"--ao-step", "inf"}, "--ao-step"},
        {{"--ao-radius", "1e4", "--ao-step", "0.015625"}, "--ao-step"},
        {{"--ao-directions", "0"}, "--ao-directions"},
        {{"--ao-directions", "4097"}, "--ao-directions"},
        {{"--ao-directions", "1.5"}, "--ao-directions"},
        {{"--ao-directions", "many"}, "--ao-directions"},
        {{"--ao-spacing", "3"}, "--ao-spacing"},
        {{"--ao-spacing", "16"}, "--ao-spacing"},
        // --ao-far 0 or in (offset, R), --ao-far-level 1..15 and a level of the store
        {{"--ao-far", "4"}, "--ao-far"},
        {{"--ao-far", "0.25"}, "--ao-far"},
        {{"--ao-far", "-1"}, "--ao-far"},
        {{"--ao-far-level", "0"}, "--ao-far-level"},
        {{"--ao-far-level", "16"}, "--ao-far-level"},
        {{"--technique", "lao", "--ao-far", "2", "--ao-far-level", "12"}, "--ao-far-level"},
        {{"--ao-form", "box"}, "--ao-form"},
        {{"--phong-gradient", "cell"}, "--phong-gradient"},
        // pwi: --pwi-segment and --pwi-step in [1/64, 1e4], the segment at most a brick; one light
        {{"--pwi-segment", "0"}, "--pwi-segment"},
        {{"--pwi-segment", "nan"}, "--pwi-segment"},
        {{"--pwi-step", "1e-9"}, "--pwi-step"},
        {{"--pwi-step", "2x"}, "--pwi-step"},
        {{"--technique", "pwi", "--scene-size", "8", "--pwi-segment", "33"}, "--pwi-segment"},
        {{"--technique", "pwi", "--scene-size", "8", "--light", "point:1,2,3", "--light", "dir:0,-1,0"}, "--light"},
        {{"--technique", "pwi", "--scene-size", "8", "--phase-g", "-0.99"}, "--phase-g"},
        // path: --spp 1..2^20 and --bounces 0..1024 whole, --seed 0..2^32-1, --phase-g (-0.99, 0.99); directional lights
        {{"--spp", "0"}, "--spp"},
        {{"--spp", "1.5"}, "--spp"},
        {{"--spp", "1048577"}, "--spp"},
        {{"--bounces", "1025"}, "--bounces"},
        {{"--bounces", "-1"}, "--bounces"},
        {{"--seed", "4294967296"}, "--seed"},
        {{"--seed", "x"}, "--seed"},
        {{"--phase-g", "0.99"}, "--phase-g"},
        {{"--phase-g", "nan"}, "--phase-g"},
        // sh: --sh-bands 2..4, --sh-radius (0, 1e4] and at most the brick, --sh-step [1/64, 1e4],
        // --sh-directions 1..4096, --sh-spacing 1|2|4|8 (and below the brick), --sh-precision 8|16,
        // --sh-visibility global|local, --env sky|uniform|a readable EXR
        {{"--sh-bands", "1"}, "--sh-bands"},
        {{"--sh-bands", "5"}, "--sh-bands"},
        {{"--sh-bands", "2.5"}, "--sh-bands"},
        {{"--sh-radius", "0"}, "--sh-radius"},
        {{"--sh-radius", "nan"}, "--sh-radius"},
        {{"--sh-step", "1e-9"}, "--sh-step"},
        {{"--sh-radius", "1e4", "--sh-step", "0.015625"}, "--sh-step"},
        {{"--sh-directions", "0"}, "--sh-directions"},
        {{"--sh-directions", "4097"}, "--sh-directions"},
        {{"--sh-spacing", "3"}, "--sh-spacing"},
        {{"--sh-spacing", "16"}, "--sh-spacing"},
        {{"--sh-precision", "12"}, "--sh-precision"},
        {{"--sh-precision", "32"}, "--sh-precision"},
        {{"--sh-visibility", "both"}, "--sh-visibility"},
        {{"--technique", "sh", "--scene-size", "8", "--sh-radius", "100"}, "--sh-radius"},
        {{"--technique", "sh", "--scene-size", "8", "--env", "no-such-map.exr"}, "no-such-map.exr"},
        // --scene-size (the built-in scene): 2..1024
        {{"--scene-size", "0"}, "--scene-size"},
        {{"--scene-size", "1"}, "--scene-size"},
        {{"--scene-size", "1025"}, "--scene-size"},
        {{"--scene-size", "16abc"}, "--scene-size"},
    };
    for (const auto& c : refused) check(c);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("%zu refused cases in %.1f s\n", refused.size(), seconds);
}

TEST_F(RenderOptions, ValidEdgeValuesRender) {
    const auto start = std::chrono::steady_clock::now();
    const std::vector<Case> valid = {
        {{"--size", "1x1"}, ""},
        {{"--size", "16X8"}, ""},
        {{"--step", "0.015625"}, ""},
        {{"--terminate-below", "0"}, ""},
        {{"--terminate-below", "0.999"}, ""},
        {{"--step", "1e6"}, ""},
        {{"--fov", "0.001"}, ""},
        {{"--fov", "179.9"}, ""},
        {{"--camera", "orthographic", "--ortho-height", "1e-3"}, ""},
        {{"--camera", "orthographic", "--ortho-height", "1e18"}, ""},
        {{"--zoom", "1e6"}, ""},
        {{"--zoom", "0.01"}, ""},
        {{"--background", "+1, 0.5 ,1e3"}, ""},
        {{"--material", "0,0,0,1e-3"}, ""},
        {{"--light", "dir:1e300,0,0"}, ""},
        {{"--light", "point:1e18,0,0:0"}, ""},
        {{"--eye", "-40,8,8", "--target", "1e18,8,8", "--up", "0,1e300,0"}, ""},
        {{"--view", "0,0,-1e-300", "--memory", "64M", "--max-frames", "1", "--repeat", "2"}, ""},
        {{"--scene-size", "2"}, ""},
        {{"--technique", "lao", "--scene-size", "8", "--ao-directions", "1", "--ao-form", "dirac"}, ""},
        {{"--technique", "pwi", "--scene-size", "8", "--pwi-segment", "32", "--pwi-step", "0.015625"}, ""},
        {{"--technique", "pwi", "--scene-size", "8", "--light", "dir:0,0,-1:2"}, ""},
        {{"--technique", "pwi", "--scene-size", "8", "--light", "point:1,2,3", "--phase-g", "0.98"}, ""},
        {{"--technique", "lao", "--scene-size", "8", "--ao-progressive"}, ""},
        {{"--technique", "phong", "--scene-size", "8", "--phong-gradient", "voxel"}, ""},
        {{"--technique", "sh", "--scene-size", "8", "--light", "cone:0,-1,0:90", "--light", "sphere:1,2,3:1e18:2"}, ""},
        {{"--technique", "path", "--scene-size", "8", "--size", "16x16", "--spp", "1", "--light", "cone:0,-1,0:0.001",
          "--light", "sphere:4,4,4:100"}, ""},
        {{"--technique", "pwi", "--scene-size", "8", "--tf", "medium:0.5,2"}, ""},
        {{"--technique", "path", "--scene-size", "8", "--size", "32x32", "--spp", "1", "--bounces", "0", "--seed",
          "4294967295", "--phase-g", "-0.98"}, ""},
        {{"--technique", "lao", "--scene-size", "8", "--ao-radius", "1e4", "--ao-offset", "9999", "--ao-step", "1e4"}, ""},
        {{"--technique", "sh", "--scene-size", "8", "--sh-bands", "2", "--sh-radius", "8", "--sh-step", "8",
          "--sh-directions", "1", "--sh-spacing", "4", "--sh-precision", "8", "--env", "uniform"}, ""},
        {{"--technique", "sh", "--scene-size", "8", "--sh-bands", "4", "--sh-radius", "0.5", "--sh-spacing", "1",
          "--sh-visibility", "local", "--light", "point:4,4,20", "--light", "dir:0,-1,0"}, ""},
    };
    for (const auto& c : valid) check(c);
    check({{"--step", "1e6", "--technique", "ea"}, ""}, ".exr");
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("%zu valid cases in %.1f s\n", valid.size() + 1, seconds);
}

// svi render --ao-progressive draws a frame per step of the refinement
// (64 directions: 4, 16, 64) and writes the last, which is the plain
// render's image; --stats counts the frames.
TEST_F(RenderOptions, ProgressiveLaoRendersEveryStepOfItsRefinement) {
    auto render = [&](bool progressive, const std::string& name) {
        const std::string png = dir_->file(name + ".png"), stats = dir_->file(name + ".json");
        std::vector<std::string> args = {"render", store_, "-o", png, "--size", "24x24", "--technique", "lao",
                                         "--ao-directions", "64", "--stats", stats};
        if (progressive) args.push_back("--ao-progressive");
        const auto r = test::runSvi(args);
        EXPECT_EQ(r.exitCode, 0) << r.output;
        std::ifstream is(stats);
        const auto frames = nlohmann::json::parse(is).at("frames").get<int>();
        std::ifstream image(png, std::ios::binary);
        return std::pair{frames, std::string(std::istreambuf_iterator<char>(image), {})};
    };
    const auto [plainFrames, plain] = render(false, "plain");
    const auto [frames, refined] = render(true, "progressive");
    EXPECT_EQ(plainFrames, 1);
    EXPECT_EQ(frames, 3);
    EXPECT_EQ(refined, plain) << "the last step's image is the plain render's";
}

// --terminate-below reaches the frame: a ray stopping at a higher
// transmittance takes fewer samples, and the image says where it stopped.
TEST_F(RenderOptions, TerminateBelowStopsRaysEarlier) {
    auto samples = [&](const std::string& below) {
        const std::string png = dir_->file("t" + below + ".png"), stats = dir_->file("t" + below + ".json");
        const auto r = test::runSvi({"render", store_, "-o", png, "--size", "24x24", "--tf", "ct-bone",
                                     "--terminate-below", below, "--stats", stats});
        EXPECT_EQ(r.exitCode, 0) << r.output;
        std::ifstream is(stats);
        return nlohmann::json::parse(is).at("samples_taken").get<uint64_t>();
    };
    const uint64_t never = samples("0"), often = samples("0.5");
    EXPECT_LT(often, never);
    EXPECT_LE(samples("0.0001"), never);
}

// --stats gives each cache update pass its seconds (pwi: its segments and
// its chains), summed over the frames, within the update's time.
TEST_F(RenderOptions, StatsGiveEachUpdatePassItsTime) {
    const std::string png = dir_->file("passes.png"), stats = dir_->file("passes.json");
    const auto r = test::runSvi({"render", store_, "-o", png, "--size", "16x16", "--technique", "pwi", "--stats", stats});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("(segments "), std::string::npos) << r.output;
    std::ifstream is(stats);
    const auto cache = nlohmann::json::parse(is).at("cache");
    const auto& passes = cache.at("pass_seconds");
    ASSERT_EQ(passes.size(), 2u) << passes;
    const double segments = passes.at("segments").get<double>(), chains = passes.at("chains").get<double>();
    EXPECT_GT(segments, 0);
    EXPECT_GT(chains, 0);
    EXPECT_LE(segments + chains, cache.at("update_seconds").get<double>());
}

}  // namespace
}  // namespace svi
