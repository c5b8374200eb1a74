// The image distances and charts of `svi bench` (render/image_compare.h,
// render/chart.h), on images whose answers are known.
#include <gtest/gtest.h>

#include <png.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "render/chart.h"
#include "render/image_compare.h"
#include "test_util.h"

namespace svi::test {
namespace {

std::vector<float> gradientImage(uint32_t w, uint32_t h) {
    std::vector<float> v(size_t(w) * h * 4);
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            float* p = &v[4 * (size_t(y) * w + x)];
            p[0] = float(x) / w, p[1] = float(y) / h, p[2] = 0.5f * float((x / 4 + y / 4) % 2), p[3] = 1;
        }
    return v;
}

TEST(ImageCompare, RelativeRmseHasItsDefinition) {
    const auto ref = gradientImage(16, 8);
    EXPECT_EQ(render::relativeRmse(ref, ref), 0.0);
    auto twice = ref;
    for (size_t i = 0; i < twice.size(); ++i)
        if (i % 4 != 3) twice[i] *= 2;
    EXPECT_NEAR(render::relativeRmse(twice, ref), 1.0, 1e-6);  // a - r = r everywhere
    auto alphaOnly = ref;
    for (size_t i = 3; i < alphaOnly.size(); i += 4) alphaOnly[i] = 0;
    EXPECT_EQ(render::relativeRmse(alphaOnly, ref), 0.0) << "alpha is not a colour channel";
    const std::vector<float> black(ref.size(), 0.0f);
    EXPECT_TRUE(std::isinf(render::relativeRmse(ref, black)));
    EXPECT_EQ(render::relativeRmse(black, black), 0.0);
}

TEST(ImageCompare, SsimIsOneForEqualImagesAndFallsWithNoiseAndBlur) {
    const uint32_t w = 48, h = 40;
    const auto ref = gradientImage(w, h);
    EXPECT_NEAR(render::ssim(ref, ref, w, h), 1.0, 1e-12);
    std::mt19937 rng(3);
    std::normal_distribution<float> n(0, 1);
    double previous = 1;
    for (float sigma : {0.01f, 0.05f, 0.2f}) {
        auto noisy = ref;
        for (size_t i = 0; i < noisy.size(); ++i)
            if (i % 4 != 3) noisy[i] = std::max(0.0f, noisy[i] + sigma * n(rng));
        const double s = render::ssim(noisy, ref, w, h);
        EXPECT_LT(s, previous) << "sigma " << sigma;
        previous = s;
    }
    EXPECT_LT(previous, 0.5);
    // A uniform brightness change keeps structure: SSIM stays high, the RMSE does not.
    auto brighter = ref;
    for (size_t i = 0; i < brighter.size(); ++i)
        if (i % 4 != 3) brighter[i] = std::min(1.0f, brighter[i] * 1.1f);
    EXPECT_GT(render::ssim(brighter, ref, w, h), 0.95);
    EXPECT_THROW(render::ssim(ref, ref, w + 1, h), std::invalid_argument);
}

TEST(Chart, WritesAPngOfTheGivenSize) {
    ScratchDir dir;
    render::Chart c;
    c.title = "test";
    c.series.push_back({"a", {200, 0, 0}, {{0.01, 0.5}, {0.1, 0.2}, {1, 0.05}}, {{0.01, 0.5}, {1, 0.05}}, {{0.5, 0.1}}});
    c.rules.push_back({0.02, "noise"});
    c.width = 400, c.height = 300;
    const std::string path = dir.file("c.png");
    render::writeChartPng(path, c);
    png_image img{};
    img.version = PNG_IMAGE_VERSION;
    ASSERT_TRUE(png_image_begin_read_from_file(&img, path.c_str()));
    EXPECT_EQ(img.width, 400u);
    EXPECT_EQ(img.height, 300u);
    png_image_free(&img);
}

}  // namespace
}  // namespace svi::test
