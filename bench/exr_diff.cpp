// svi_exr_diff: the distance between two renders of one scene by different
// renderers, for the side-by-side benches (cycles-compare.sh). Both are
// premultiplied RGBA EXRs of the same size (svi's, and Cycles' with a
// transparent film).
//
//   svi_exr_diff REF.exr IMG.exr [IMG2.exr] [--png OUT.png] [--diff-png D.png --diff-scale K]
//
// With IMG2 (the same render with another seed), IMG is their mean, and the
// noise of that mean is measured from their difference: rms(IMG - IMG2) / 2
// relative to the reference's rms. Printed as one JSON object: the relative
// RMSE of the colour channels (what renders of one scene differ by, noise
// included), the same per channel, the ratio of the images' sums per channel
// (a bias in the light shows there, noise averages out), and the noise.
// --png writes IMG over black as sRGB; --diff-png |IMG - REF| * K.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "render/image_io.h"

namespace {

using svi::render::readExr;

int usage() {
    std::fprintf(stderr,
                 "usage: svi_exr_diff REF.exr IMG.exr [IMG2.exr] [--png OUT.png] [--diff-png D.png --diff-scale K]\n");
    return 2;
}

}  // namespace

int main(int argc, char** argv) {
    std::vector<std::string> files;
    std::string png, diffPng;
    double diffScale = 1;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        const bool valued = a == "--png" || a == "--diff-png" || a == "--diff-scale";
        if (valued && i + 1 < argc) {
            const std::string v = argv[++i];
            if (a == "--png") png = v;
            else if (a == "--diff-png") diffPng = v;
            else diffScale = std::atof(v.c_str());
        } else if (a.rfind("--", 0) == 0) {
            return usage();
        } else {
            files.push_back(a);
        }
    }
    if (files.size() < 2 || files.size() > 3) return usage();
    try {
        uint32_t w = 0, h = 0, w2 = 0, h2 = 0;
        const std::vector<float> ref = readExr(files[0], w, h);
        std::vector<float> img = readExr(files[1], w2, h2);
        if (w2 != w || h2 != h) throw std::runtime_error(files[1] + ": not the size of " + files[0]);
        double noise2 = -1;
        if (files.size() == 3) {
            uint32_t w3 = 0, h3 = 0;
            const std::vector<float> other = readExr(files[2], w3, h3);
            if (w3 != w || h3 != h) throw std::runtime_error(files[2] + ": not the size of " + files[0]);
            noise2 = 0;
            for (size_t i = 0; i < img.size(); ++i) {
                if (i % 4 != 3) noise2 += 0.25 * (double(img[i]) - other[i]) * (double(img[i]) - other[i]);
                img[i] = 0.5f * (img[i] + other[i]);
            }
        }
        double d2[3] = {0, 0, 0}, r2[3] = {0, 0, 0}, sumRef[3] = {0, 0, 0}, sumImg[3] = {0, 0, 0};
        for (size_t i = 0; i < ref.size(); i += 4)
            for (int c = 0; c < 3; ++c) {
                const double a = ref[i + c], b = img[i + c];
                d2[c] += (b - a) * (b - a);
                r2[c] += a * a;
                sumRef[c] += a;
                sumImg[c] += b;
            }
        const double rAll = r2[0] + r2[1] + r2[2];
        std::printf("{\"pixels\": %u, \"relative_rmse\": %.6g, \"relative_rmse_rgb\": [%.6g, %.6g, %.6g], "
                    "\"sum_ratio_rgb\": [%.6g, %.6g, %.6g]",
                    w * h, std::sqrt((d2[0] + d2[1] + d2[2]) / rAll), std::sqrt(d2[0] / r2[0]), std::sqrt(d2[1] / r2[1]),
                    std::sqrt(d2[2] / r2[2]), sumImg[0] / sumRef[0], sumImg[1] / sumRef[1], sumImg[2] / sumRef[2]);
        if (noise2 >= 0) std::printf(", \"noise_of_mean\": %.6g", std::sqrt(noise2 / rAll));
        std::printf("}\n");
        if (!png.empty()) svi::render::writePng(png, w, h, img, {0, 0, 0});
        if (!diffPng.empty()) {
            std::vector<float> d(img.size());
            for (size_t i = 0; i < img.size(); i += 4) {
                for (int c = 0; c < 3; ++c) d[i + c] = float(std::abs(double(img[i + c]) - ref[i + c]) * diffScale);
                d[i + 3] = 1;
            }
            svi::render::writePng(diffPng, w, h, d, {0, 0, 0});
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "svi_exr_diff: %s\n", e.what());
        return 1;
    }
    return 0;
}
