// SVI_VALIDATION: what each word asks for, and a typo refused rather than
// silently ignored. (The layer's messages failing a test are GpuTest's; the
// exit status of `svi render` under `fail` is tests/cli/test_validation_exit.cpp.)
#include <gtest/gtest.h>

#include "gpu/context.h"

namespace svi::gpu {
namespace {

TEST(ValidationSettings, WordsOfSviValidation) {
    auto off = [](const char* v) {
        auto r = parseValidation(v);
        return r.ok() && !r.value().enabled && !r.value().failOnMessage && !r.value().synchronization;
    };
    EXPECT_TRUE(off(nullptr));
    EXPECT_TRUE(off(""));
    EXPECT_TRUE(off("0"));
    auto one = parseValidation("1");
    ASSERT_TRUE(one.ok());
    EXPECT_TRUE(one.value().enabled);
    EXPECT_FALSE(one.value().failOnMessage);
    EXPECT_FALSE(one.value().synchronization);
    EXPECT_FALSE(one.value().gpuAssisted);
    auto all = parseValidation("sync,fail,gpu");
    ASSERT_TRUE(all.ok());
    EXPECT_TRUE(all.value().enabled);
    EXPECT_TRUE(all.value().failOnMessage);
    EXPECT_TRUE(all.value().synchronization);
    EXPECT_TRUE(all.value().gpuAssisted);
    auto fail = parseValidation("fail");
    ASSERT_TRUE(fail.ok());
    EXPECT_TRUE(fail.value().enabled) << "any word turns the layer on";
    EXPECT_TRUE(fail.value().failOnMessage);
    for (const char* bad : {"snyc", "1,", "sync fail", "no"}) {
        auto r = parseValidation(bad);
        ASSERT_FALSE(r.ok()) << bad;
        EXPECT_NE(r.error().message.find("SVI_VALIDATION"), std::string::npos) << r.error().message;
    }
}

}  // namespace
}  // namespace svi::gpu
