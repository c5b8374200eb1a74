// `svi render` under SVI_VALIDATION: messages are printed; with the word
// `fail` any message makes the exit status 1. A real message is provoked
// without touching svi: the layer's best-practices checks
// (VK_LAYER_ENABLES) warn about svi's small allocations on lavapipe.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "test_util.h"

namespace svi {
namespace {

// Sets an environment variable (inherited by svi) and restores it.
struct EnvGuard {
    std::string name;
    std::optional<std::string> old;
    EnvGuard(std::string n, const char* v) : name(std::move(n)) {
        if (const char* o = std::getenv(name.c_str())) old = o;
        ::setenv(name.c_str(), v, 1);
    }
    ~EnvGuard() { old ? ::setenv(name.c_str(), old->c_str(), 1) : ::unsetenv(name.c_str()); }
};

TEST(ValidationExit, FailMakesAnyMessageExitOne) {
    test::ScratchDir dir;
    const std::string store = dir.file("p.vdb");
    ASSERT_EQ(test::runSvi({"generate", "phantom", store, "--size", "16"}).exitCode, 0);
    auto render = [&](const char* validation, bool provoke) {
        EnvGuard v("SVI_VALIDATION", validation);
        std::unique_ptr<EnvGuard> bp;
        if (provoke) bp = std::make_unique<EnvGuard>("VK_LAYER_ENABLES", "VK_VALIDATION_FEATURE_ENABLE_BEST_PRACTICES_EXT");
        const std::string out = dir.file(std::string(validation) + (provoke ? "-bp" : "") + ".png");
        auto r = test::runSvi({"render", store, "-o", out, "--size", "16x16"});
        EXPECT_TRUE(std::filesystem::exists(out)) << "the image is written either way\n" << r.output;
        return r;
    };
    auto clean = render("fail", false);
    EXPECT_EQ(clean.exitCode, 0) << clean.output;
    EXPECT_EQ(clean.output.find("svi render: validation"), std::string::npos) << clean.output;

    auto shown = render("1", true);
    EXPECT_EQ(shown.exitCode, 0) << "without fail the messages are only printed\n" << shown.output;
    EXPECT_NE(shown.output.find("svi render: validation warning: "), std::string::npos) << shown.output;

    auto failed = render("fail", true);
    EXPECT_EQ(failed.exitCode, 1) << failed.output;
    EXPECT_NE(failed.output.find("svi render: validation warning: "), std::string::npos) << failed.output;
    EXPECT_NE(failed.output.find("validation message(s) and SVI_VALIDATION has fail: exit 1"), std::string::npos)
        << failed.output;
}

TEST(ValidationExit, UnknownWordIsRefused) {
    test::ScratchDir dir;
    EnvGuard v("SVI_VALIDATION", "snyc");
    auto r = test::runSvi({"render", "-o", dir.file("o.png"), "--size", "8x8", "--scene-size", "16"});
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("SVI_VALIDATION=snyc: unknown word 'snyc'"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace svi
