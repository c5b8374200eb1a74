#include "render/chart.h"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "render/bitmap_font.h"
#include "sparse/errors.h"

namespace svi::render {

namespace {

using Rgb = std::array<uint8_t, 3>;

struct Canvas {
    int w, h;
    std::vector<uint8_t> rgb;
    Canvas(int w_, int h_) : w(w_), h(h_), rgb(size_t(w_) * size_t(h_) * 3, 255) {}
    void put(int x, int y, Rgb c) {
        if (x < 0 || y < 0 || x >= w || y >= h) return;
        std::copy(c.begin(), c.end(), rgb.begin() + 3 * (ptrdiff_t(y) * w + x));
    }
    void rect(int x0, int y0, int x1, int y1, Rgb c) {
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) put(x, y, c);
    }
    // A line `width` pixels wide; every `dash` pixels on and off when dash > 0.
    void line(double x0, double y0, double x1, double y1, Rgb c, int width = 2, int dash = 0) {
        const double len = std::max(std::abs(x1 - x0), std::abs(y1 - y0));
        const int n = std::max(1, int(std::ceil(len)));
        for (int i = 0; i <= n; ++i) {
            if (dash > 0 && (i / dash) % 2) continue;
            const double t = double(i) / n;
            const int x = int(std::lround(x0 + t * (x1 - x0))), y = int(std::lround(y0 + t * (y1 - y0)));
            rect(x - width / 2, y - width / 2, x - width / 2 + width - 1, y - width / 2 + width - 1, c);
        }
    }
    void disc(int cx, int cy, int r, Rgb c, bool hollow) {
        for (int y = -r; y <= r; ++y)
            for (int x = -r; x <= r; ++x) {
                const int d2 = x * x + y * y;
                if (d2 > r * r + r) continue;
                if (hollow && d2 < (r - 2) * (r - 2)) continue;
                put(cx + x, cy + y, c);
            }
    }
    void text(const std::string& s, int x, int y, int scale, Rgb c) {
        drawText5x7(s, x, y, scale, [&](int px, int py) { put(px, py, c); });
    }
};

// A decade's label: 0.01, 0.1, 1, 10, 100, 1000, else 1e-3 or 1e4.
std::string decadeLabel(int k) {
    if (k >= 0 && k <= 3) return std::string("1") + std::string(size_t(k), '0');
    if (k == -1) return "0.1";
    if (k == -2) return "0.01";
    return "1e" + std::to_string(k);
}

struct Axis {
    int lo = 0, hi = 1;  // decades
    void fit(double vmin, double vmax) {
        lo = int(std::floor(std::log10(vmin)));
        hi = int(std::ceil(std::log10(vmax)));
        if (hi <= lo) hi = lo + 1;
    }
    double frac(double v) const { return (std::log10(v) - lo) / double(hi - lo); }
};

}  // namespace

void writeChartPng(const std::string& path, const Chart& chart) {
    const int W = int(chart.width), H = int(chart.height);
    const int left = 80, right = 230, top = 64, bottom = 56;
    const int px0 = left, px1 = W - right, py0 = top, py1 = H - bottom;
    Canvas cv(W, H);
    const Rgb ink{30, 30, 30}, grid{225, 225, 225}, minor{242, 242, 242};

    double xmin = std::numeric_limits<double>::max(), xmax = 0, ymin = xmin, ymax = 0;
    auto include = [&](const ChartPoint& p) {
        if (!(p.x > 0 && p.y > 0) || !std::isfinite(p.x) || !std::isfinite(p.y)) return;
        xmin = std::min(xmin, p.x), xmax = std::max(xmax, p.x), ymin = std::min(ymin, p.y), ymax = std::max(ymax, p.y);
    };
    for (const auto& s : chart.series) {
        for (const auto& p : s.points) include(p);
        for (const auto& p : s.rings) include(p);
    }
    for (const auto& r : chart.rules) include({xmin < xmax ? xmin : 1, r.y});
    if (xmax == 0) xmin = 1, xmax = 10, ymin = 0.01, ymax = 1;
    Axis ax, ay;
    ax.fit(xmin, xmax);
    ay.fit(ymin, ymax);
    auto X = [&](double v) { return px0 + ax.frac(v) * (px1 - px0); };
    auto Y = [&](double v) { return py1 - ay.frac(v) * (py1 - py0); };

    // Grid: decades and their 2..9 multiples.
    for (int k = ax.lo; k < ax.hi; ++k)
        for (int m = 2; m < 10; ++m) cv.line(X(m * std::pow(10.0, k)), py0, X(m * std::pow(10.0, k)), py1, minor, 1);
    for (int k = ay.lo; k < ay.hi; ++k)
        for (int m = 2; m < 10; ++m) cv.line(px0, Y(m * std::pow(10.0, k)), px1, Y(m * std::pow(10.0, k)), minor, 1);
    for (int k = ax.lo; k <= ax.hi; ++k) {
        const double x = X(std::pow(10.0, k));
        cv.line(x, py0, x, py1, grid, 1);
        const std::string l = decadeLabel(k);
        cv.text(l, int(x) - textWidth5x7(l, 2) / 2, py1 + 8, 2, ink);
    }
    for (int k = ay.lo; k <= ay.hi; ++k) {
        const double y = Y(std::pow(10.0, k));
        cv.line(px0, y, px1, y, grid, 1);
        const std::string l = decadeLabel(k);
        cv.text(l, px0 - 8 - textWidth5x7(l, 2), int(y) - 7, 2, ink);
    }
    cv.line(px0, py0, px0, py1, ink, 2);
    cv.line(px0, py1, px1, py1, ink, 2);

    for (const auto& r : chart.rules) {
        if (!(r.y > 0)) continue;
        cv.line(px0, Y(r.y), px1, Y(r.y), {120, 120, 120}, 1, 6);
        cv.text(r.label, px1 - textWidth5x7(r.label, 1) - 4, int(Y(r.y)) - 10, 1, {90, 90, 90});
    }
    for (const auto& s : chart.series) {
        for (size_t i = 1; i < s.line.size(); ++i)
            cv.line(X(s.line[i - 1].x), Y(s.line[i - 1].y), X(s.line[i].x), Y(s.line[i].y), s.color, 2);
        for (const auto& p : s.points)
            if (p.x > 0 && p.y > 0 && std::isfinite(p.y)) cv.disc(int(X(p.x)), int(Y(p.y)), 5, s.color, false);
        for (const auto& p : s.rings)
            if (p.x > 0 && p.y > 0 && std::isfinite(p.y)) cv.disc(int(X(p.x)), int(Y(p.y)), 9, s.color, true);
    }

    cv.text(chart.title, left, 12, 2, ink);
    cv.text(chart.subtitle, left, 36, 1, {80, 80, 80});
    cv.text(chart.xLabel, (px0 + px1) / 2 - textWidth5x7(chart.xLabel, 2) / 2, H - 24, 2, ink);
    cv.text(chart.yLabel, 8, py0 - 18, 1, ink);
    int ly = py0;
    for (const auto& s : chart.series) {
        cv.disc(px1 + 24, ly + 7, 5, s.color, false);
        cv.line(px1 + 12, ly + 7, px1 + 36, ly + 7, s.color, 2);
        cv.text(s.label, px1 + 44, ly, 2, ink);
        ly += 26;
    }
    bool anyRings = false;
    for (const auto& s : chart.series) anyRings |= !s.rings.empty();
    if (anyRings) {
        cv.disc(px1 + 24, ly + 7, 9, ink, true);
        cv.text("auto", px1 + 44, ly, 2, ink);
        ly += 26;
    }
    if (!chart.lineNote.empty()) cv.text(chart.lineNote, px1 + 12, ly + 6, 1, {80, 80, 80});

    png_image img{};
    img.version = PNG_IMAGE_VERSION;
    img.width = uint32_t(W);
    img.height = uint32_t(H);
    img.format = PNG_FORMAT_RGB;
    if (!png_image_write_to_file(&img, path.c_str(), 0, cv.rgb.data(), 0, nullptr))
        throw IoError("cannot write the chart " + path + ": " + img.message);
}

}  // namespace svi::render
