#include "render/image_compare.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace svi::render {

double relativeRmse(std::span<const float> image, std::span<const float> reference) {
    if (image.size() != reference.size() || image.size() % 4)
        throw std::invalid_argument("relativeRmse: images of different sizes");
    double diff = 0, ref = 0;
    for (size_t i = 0; i < image.size(); ++i) {
        if (i % 4 == 3) continue;  // alpha
        const double d = double(image[i]) - double(reference[i]);
        diff += d * d;
        ref += double(reference[i]) * double(reference[i]);
    }
    if (ref == 0) return diff == 0 ? 0 : std::numeric_limits<double>::infinity();
    return std::sqrt(diff / ref);
}

namespace {

double srgb(double c) {
    c = std::clamp(c, 0.0, 1.0);
    return c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1 / 2.4) - 0.055;
}

std::vector<double> displayedLuma(std::span<const float> rgba) {
    std::vector<double> y(rgba.size() / 4);
    for (size_t p = 0; p < y.size(); ++p)
        y[p] = 0.2126 * srgb(rgba[4 * p]) + 0.7152 * srgb(rgba[4 * p + 1]) + 0.0722 * srgb(rgba[4 * p + 2]);
    return y;
}

}  // namespace

double ssim(std::span<const float> image, std::span<const float> reference, uint32_t width, uint32_t height) {
    if (image.size() != reference.size() || image.size() != size_t(width) * height * 4)
        throw std::invalid_argument("ssim: images of different sizes");
    const std::vector<double> a = displayedLuma(image), b = displayedLuma(reference);
    const int radius = int(std::min<uint32_t>({5, (width - 1) / 2, (height - 1) / 2}));
    std::vector<double> w(size_t(2 * radius + 1));
    double wsum = 0;
    for (int k = -radius; k <= radius; ++k) wsum += w[size_t(k + radius)] = std::exp(-double(k * k) / (2 * 1.5 * 1.5));
    for (double& v : w) v /= wsum;
    const double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03;
    double sum = 0;
    uint64_t windows = 0;
    for (int cy = radius; cy + radius < int(height); ++cy)
        for (int cx = radius; cx + radius < int(width); ++cx) {
            double ma = 0, mb = 0, saa = 0, sbb = 0, sab = 0;
            for (int dy = -radius; dy <= radius; ++dy)
                for (int dx = -radius; dx <= radius; ++dx) {
                    const double wk = w[size_t(dy + radius)] * w[size_t(dx + radius)];
                    const size_t p = size_t(cy + dy) * width + size_t(cx + dx);
                    ma += wk * a[p];
                    mb += wk * b[p];
                    saa += wk * a[p] * a[p];
                    sbb += wk * b[p] * b[p];
                    sab += wk * a[p] * b[p];
                }
            const double va = saa - ma * ma, vb = sbb - mb * mb, cov = sab - ma * mb;
            sum += (2 * ma * mb + c1) * (2 * cov + c2) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
            ++windows;
        }
    return sum / double(windows);
}

}  // namespace svi::render
