// Transfer functions, cameras, lights, the technique registry and the svi
// render command's handling of bad input (exit code 2, the field named).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <glm/glm.hpp>

#include "illumination/technique.h"
#include "render/camera.h"
#include "render/transfer_function.h"
#include "sparse/errors.h"
#include "test_util.h"

namespace svi {
namespace {

using render::TransferFunction;

TEST(TransferFunction, PiecewiseLinearAndClamped) {
    TransferFunction tf({{10, {0, 0, 0, 0}}, {20, {1, 0.5, 0, 1}}});
    EXPECT_EQ(tf.evaluate(0).a, 0);
    EXPECT_DOUBLE_EQ(tf.evaluate(15).a, 0.5);
    EXPECT_DOUBLE_EQ(tf.evaluate(15).g, 0.25);
    EXPECT_EQ(tf.evaluate(99).r, 1);
    EXPECT_DOUBLE_EQ(tf.maxOpacity(0, 12), 0.2);
    EXPECT_EQ(tf.maxOpacity(0, 10), 0);
    TransferFunction peak({{0, {0, 0, 0, 0}}, {5, {1, 1, 1, 0.7}}, {10, {0, 0, 0, 0}}});
    EXPECT_DOUBLE_EQ(peak.maxOpacity(1, 9), 0.7) << "a control point inside the interval";
}

TEST(TransferFunction, JsonNormalisedAndErrorsNameTheField) {
    auto tf = TransferFunction::fromJson(
        R"({"svi_transfer_function": 1, "space": "normalized", "points": [{"value": 0.5, "rgba": [1, 0, 0, 0.5]}]})",
        "t.json", {100, 300});
    EXPECT_EQ(tf.points()[0].value, 200);
    auto fails = [](const std::string& text, const std::string& field) {
        try {
            TransferFunction::fromJson(text, "t.json", {0, 1});
            ADD_FAILURE() << "accepted: " << text;
        } catch (const InputError& e) {
            EXPECT_EQ(e.file(), "t.json");
            EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
        }
    };
    fails("{", "invalid JSON");
    fails(R"({"points": []})", "svi_transfer_function");
    fails(R"({"svi_transfer_function": 1, "points": []})", "points");
    fails(R"({"svi_transfer_function": 1, "points": [{"value": 0, "rgba": [1, 2, 0, 0]}]})", "points[0].rgba");
    fails(R"({"svi_transfer_function": 1, "points": [{"value": "x", "rgba": [1, 1, 0, 0]}]})", "points[0].value");
    fails(R"({"svi_transfer_function": 1, "space": "log", "points": [{"value": 0, "rgba": [1, 1, 0, 0]}]})", "space");
    fails(R"({"svi_transfer_function": 1, "colour": 1, "points": [{"value": 0, "rgba": [1, 1, 0, 0]}]})", "colour");
}

TEST(TransferFunction, ParaViewColourMapImport) {
    auto tf = TransferFunction::fromJson(
        R"([{"Name": "x", "ColorSpace": "RGB", "RGBPoints": [0, 0, 0, 1, 10, 1, 0, 0], "Points": [0, 0, 0.5, 0, 10, 0.8, 0.5, 0]}])",
        "pv.json", {0, 1});
    EXPECT_DOUBLE_EQ(tf.evaluate(5).r, 0.5);
    EXPECT_DOUBLE_EQ(tf.evaluate(5).b, 0.5);
    EXPECT_DOUBLE_EQ(tf.evaluate(5).a, 0.4);
}

// The physical medium: sigma_t = v (sigma_a + sigma_s) per delta_ref, so
// −ln(1 − α(v)) = k v, within the piecewise-linear bound (k h)² / 8 (h the
// control points' spacing), and the albedo as colour; nothing below 0.
TEST(TransferFunction, MediumExtinctionIsLinearInTheValue) {
    const double sa = 0.1, ss = 1.5, k = sa + ss, hi = 5.7;
    const auto tf = TransferFunction::fromArgument("medium:0.1,1.5", {-1, hi});
    const double h = hi / 256, bound = (k * h) * (k * h) / 8;
    double worst = 0;
    for (int i = 0; i <= 1000; ++i) {
        const double v = hi * i / 1000;
        const auto c = tf.evaluate(v);
        worst = std::max(worst, std::abs(-std::log(1 - c.a) - k * v));
        EXPECT_NEAR(c.r, ss / k, 1e-12);
        EXPECT_EQ(c.r, c.b);
    }
    std::printf("[ figures ] medium:0.1,1.5 over [0, 5.7]: worst |−ln(1 − α) − k v| %.2e, bound %.2e\n", worst, bound);
    EXPECT_LE(worst, bound * 1.01);  // the bound is reached at v = 0's first interval
    EXPECT_GT(worst, 0.0) << "a piecewise-linear table, not the curve";
    EXPECT_EQ(tf.evaluate(-0.5).a, 0);
    for (const char* bad : {"medium:-1,2", "medium:0,0", "medium:1", "medium:1,2,3", "medium:x,1", "medium:nan,1"}) {
        try {
            TransferFunction::fromArgument(bad, {0, 1});
            ADD_FAILURE() << bad;
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("--tf"), std::string::npos) << bad << ": " << e.what();
        }
    }
}

TEST(TransferFunction, PresetsCoverTheValueRange) {
    for (const auto& n : TransferFunction::presetNames()) {
        auto tf = TransferFunction::preset(n, {-1000, 3000});
        EXPECT_EQ(tf.points().front().value, -1000) << n;
        EXPECT_EQ(tf.points().back().value, 3000) << n;
    }
    try {
        TransferFunction::preset("nope", {0, 1});
        ADD_FAILURE();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("ct-bone"), std::string::npos);
    }
}

TEST(Camera, BadCamerasAreRefused) {
    render::Camera c;
    c.up = {0, 0, 0};
    EXPECT_THROW(c.validate(), InputError);
    c = {};
    c.target = c.eye;
    EXPECT_THROW(c.validate(), InputError);
    c = {};
    c.up = c.target - c.eye;
    EXPECT_THROW(c.validate(), InputError);
    c = {};
    c.vfovDegrees = 180;
    EXPECT_THROW(c.validate(), InputError);
}

TEST(Camera, FramingLooksAtTheCentreAndRaysCoverTheImage) {
    auto c = render::frameBox({0, 0, 0}, {10, 20, 30}, render::Projection::Perspective);
    c.validate();
    EXPECT_EQ(c.target, glm::dvec3(5, 10, 15));
    auto b = render::basis(c, 4, 2);
    auto centre = render::primaryRay(c, b, 4, 2, 2, 1);  // pixel centre just right/below the image centre
    EXPECT_GT(glm::dot(centre.dir, b.forward), 0.97);
    auto topLeft = render::primaryRay(c, b, 4, 2, 0, 0);
    EXPECT_GT(glm::dot(topLeft.dir, glm::normalize(b.up)), 0) << "row 0 is the top";
}

TEST(Lights, ParseAndReject) {
    auto l = illumination::parseLight("dir:0,-2,0");
    EXPECT_EQ(l.vector, glm::dvec3(0, -1, 0));
    auto p = illumination::parseLight("point:1,2,3:0.5");
    EXPECT_EQ(p.kind, illumination::Light::Kind::Point);
    EXPECT_EQ(p.color, glm::dvec3(0.5));
    EXPECT_THROW(illumination::parseLight("dir:0,0,0"), InputError);
    EXPECT_THROW(illumination::parseLight("spot:1,2,3"), InputError);
    EXPECT_THROW(illumination::parseLight("dir:1,2"), InputError);
}

TEST(Techniques, RegistryListsNamesOnUnknown) {
    EXPECT_EQ(illumination::techniqueNames(), "ea, phong, lao, pwi, path, sh");
    EXPECT_EQ(illumination::findTechnique("phong").name(), "phong");
    try {
        illumination::findTechnique("ssao");
        ADD_FAILURE();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("ea, phong, lao, pwi, path, sh"), std::string::npos);
    }
}

class RenderCommand : public ::testing::Test {
protected:
    test::ScratchDir dir;
    std::string store() {
        std::string p = dir.file("p.vdb");
        auto r = test::runSvi({"generate", "phantom", p, "--size", "32"});
        EXPECT_EQ(r.exitCode, 0) << r.output;
        return p;
    }
    void expectBadInput(const std::vector<std::string>& args, const std::string& mention) {
        auto r = test::runSvi(args);
        EXPECT_EQ(r.exitCode, 2) << r.output;
        EXPECT_NE(r.output.find(mention), std::string::npos) << r.output;
    }
};

TEST_F(RenderCommand, BadInputExitsWithTwoAndNamesTheProblem) {
    std::string s = store(), out = dir.file("o.png");
    expectBadInput({"render", s, "-o", out, "--technique", "xray"}, "ea, phong");
    test::writeFile(dir.file("bad.json"), "{\"svi_transfer_function\": 1, \"points\": [{\"value\": 0}]}");
    expectBadInput({"render", s, "-o", out, "--tf", dir.file("bad.json")}, "points[0]");
    expectBadInput({"render", s, "-o", out, "--up", "0,0,0"}, "--up");
    expectBadInput({"render", s, "-o", out, "--eye", "1,2,3", "--target", "1,2,3"}, "--target");
    expectBadInput({"render", dir.file("missing.vdb"), "-o", out}, "missing.vdb");
    expectBadInput({"render", s, "-o", out, "--tf", "bones"}, "ct-bone");
    expectBadInput({"render", s, "-o", out, "--light", "sun:1,1,1"}, "--light");
    expectBadInput({"render", s, "-o", dir.file("o.jpg")}, ".png or .exr");
}

TEST_F(RenderCommand, RendersAndWritesStats) {
    std::string s = store();
    auto r = test::runSvi({"render", s, "-o", dir.file("o.exr"), "--size", "32x24", "--tf", "ct-soft", "--stats",
                           dir.file("s.json"), "--light", "dir:-1,-1,-1"});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("device ["), std::string::npos) << "the log names the device";
    std::string stats = test::readFile(dir.file("s.json"));
    for (const char* key : {"device", "frame_seconds", "samples_taken", "bricks_resident", "bytes_on_device"})
        EXPECT_NE(stats.find(key), std::string::npos) << key;
}

}  // namespace
}  // namespace svi
