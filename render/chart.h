// Log-log scatter charts as PNG (`svi bench`: time against error), drawn
// with libpng and the 5x7 font: nothing to install for a chart.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace svi::render {

struct ChartPoint {
    double x = 0, y = 0;  // both > 0 (points elsewhere are left out)
};

struct ChartSeries {
    std::string label;
    std::array<uint8_t, 3> color{0, 0, 0};
    std::vector<ChartPoint> points;  // markers
    std::vector<ChartPoint> line;    // a polyline through them (a Pareto front), may be empty
    std::vector<ChartPoint> rings;   // second kind of marker (hollow): other choices, e.g. automatic ones
};

/// A horizontal dashed line across the plot (a noise floor), labelled at its right end.
struct ChartRule {
    double y = 0;
    std::string label;
};

struct Chart {
    std::string title, subtitle, xLabel, yLabel;
    std::vector<ChartSeries> series;
    std::vector<ChartRule> rules;
    std::string lineNote = "line: pareto front";  // what the series' lines are, under the legend (empty: nothing)
    uint32_t width = 960, height = 640;
};

/// Draws `chart` with logarithmic axes spanning whole decades around its
/// points, a legend on the right, and writes it to `path`. Throws IoError.
void writeChartPng(const std::string& path, const Chart& chart);

}  // namespace svi::render
