// svi_contact_sheet: tiles PNG images into one labelled grid, so the gallery
// (bench/gallery.sh) needs nothing beyond what the project already links
// (libpng); ImageMagick's montage is not a dependency.
//
//   svi_contact_sheet OUT.png COLUMNS [--tile N] LABEL=IN.png [LABEL=IN.png ...]
//
// Every tile takes the size of the first image, or N x N pixels with --tile
// (box-filtered down, to keep the sheet small); each gets its label under it
// in the 5x7 pixel font of render/bitmap_font.h, white on black.
#include <png.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "render/bitmap_font.h"

namespace {

struct Image {
    uint32_t width = 0, height = 0;
    std::vector<uint8_t> rgb;
};

bool readPng(const std::string& path, Image& out) {
    png_image img{};
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&img, path.c_str())) return false;
    img.format = PNG_FORMAT_RGB;
    out.width = img.width;
    out.height = img.height;
    out.rgb.resize(PNG_IMAGE_SIZE(img));
    png_color black{0, 0, 0};  // transparent parts go over black, as svi render's default background
    if (!png_image_finish_read(&img, &black, out.rgb.data(), 0, nullptr)) return false;
    return true;
}

void drawText(Image& img, uint32_t x0, uint32_t y0, const std::string& text) {
    svi::render::drawText5x7(text, int(x0), int(y0), 1, [&](int x, int y) {
        if (x < 0 || y < 0 || uint32_t(x) >= img.width || uint32_t(y) >= img.height) return;
        std::memset(&img.rgb[3 * (size_t(y) * img.width + uint32_t(x))], 230, 3);
    });
}

/// Box filter: each output pixel averages the input pixels whose centres fall
/// in its footprint (nearest one when enlarging).
Image resize(const Image& in, uint32_t w, uint32_t h) {
    Image out;
    out.width = w;
    out.height = h;
    out.rgb.resize(size_t(w) * h * 3);
    const double sx = double(in.width) / w, sy = double(in.height) / h;
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            uint32_t x0 = uint32_t(x * sx), x1 = std::max(x0 + 1, uint32_t((x + 1) * sx));
            uint32_t y0 = uint32_t(y * sy), y1 = std::max(y0 + 1, uint32_t((y + 1) * sy));
            x1 = std::min(x1, in.width);
            y1 = std::min(y1, in.height);
            for (int c = 0; c < 3; ++c) {
                double sum = 0;
                for (uint32_t v = y0; v < y1; ++v)
                    for (uint32_t u = x0; u < x1; ++u) sum += in.rgb[3 * (size_t(v) * in.width + u) + c];
                out.rgb[3 * (size_t(y) * w + x) + c] = uint8_t(std::lround(sum / double((x1 - x0) * (y1 - y0))));
            }
        }
    return out;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: svi_contact_sheet OUT.png COLUMNS [--tile N] LABEL=IN.png [LABEL=IN.png ...]\n");
        return 2;
    }
    const std::string out = argv[1];
    const int columns = std::atoi(argv[2]);
    if (columns < 1) {
        std::fprintf(stderr, "svi_contact_sheet: COLUMNS: '%s' is not a positive number\n", argv[2]);
        return 2;
    }
    std::vector<std::pair<std::string, Image>> tiles;
    uint32_t tile = 0;
    for (int i = 3; i < argc; ++i) {
        std::string arg = argv[i];
        if (arg == "--tile" && i + 1 < argc) {
            tile = uint32_t(std::atoi(argv[++i]));
            continue;
        }
        const size_t eq = arg.find('=');
        std::string label = eq == std::string::npos ? "" : arg.substr(0, eq);
        std::string path = eq == std::string::npos ? arg : arg.substr(eq + 1);
        Image img;
        if (!readPng(path, img)) {
            std::fprintf(stderr, "svi_contact_sheet: %s: cannot read this PNG\n", path.c_str());
            return 1;
        }
        if (tile > 0 && (img.width != tile || img.height != tile)) img = resize(img, tile, tile);
        tiles.emplace_back(label, std::move(img));
    }
    if (tiles.empty()) {
        std::fprintf(stderr, "svi_contact_sheet: no images given\n");
        return 2;
    }
    const uint32_t tw = tiles[0].second.width, th = tiles[0].second.height, labelH = 12, gap = 2;
    const uint32_t cols = std::min<uint32_t>(uint32_t(columns), uint32_t(tiles.size()));
    const uint32_t rows = uint32_t((tiles.size() + cols - 1) / cols);
    Image sheet;
    sheet.width = cols * tw + (cols - 1) * gap;
    sheet.height = rows * (th + labelH) + (rows - 1) * gap;
    sheet.rgb.assign(size_t(sheet.width) * sheet.height * 3, 0);
    for (size_t t = 0; t < tiles.size(); ++t) {
        const uint32_t x0 = uint32_t(t % cols) * (tw + gap), y0 = uint32_t(t / cols) * (th + labelH + gap);
        const Image& img = tiles[t].second;
        for (uint32_t y = 0; y < std::min(th, img.height); ++y)
            std::memcpy(&sheet.rgb[3 * (size_t(y0 + y) * sheet.width + x0)], &img.rgb[3 * size_t(y) * img.width],
                        3 * size_t(std::min(tw, img.width)));
        drawText(sheet, x0 + 3, y0 + th + 3, tiles[t].first);
    }
    png_image pi{};
    pi.version = PNG_IMAGE_VERSION;
    pi.width = sheet.width;
    pi.height = sheet.height;
    pi.format = PNG_FORMAT_RGB;
    if (!png_image_write_to_file(&pi, out.c_str(), 0, sheet.rgb.data(), 0, nullptr)) {
        std::fprintf(stderr, "svi_contact_sheet: %s: cannot write (%s)\n", out.c_str(), pi.message);
        return 1;
    }
    return 0;
}
