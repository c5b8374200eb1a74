// svi_chart: a log-log chart of (x, y) points read from standard input, one
// "SERIES X Y" line each, drawn with svi::render's chart (scaling.sh: frame
// time against samples taken). Each series is drawn as markers joined in
// the order given.
//
//   svi_chart OUT.png TITLE XLABEL YLABEL [SUBTITLE [LINE_NOTE]] < points.txt
#include <cstdio>
#include <iostream>
#include <map>
#include <sstream>
#include <string>

#include "render/chart.h"

int main(int argc, char** argv) {
    if (argc < 5) {
        std::fprintf(stderr, "usage: svi_chart OUT.png TITLE XLABEL YLABEL [SUBTITLE [LINE_NOTE]] < 'SERIES X Y' lines\n");
        return 2;
    }
    svi::render::Chart chart;
    chart.title = argv[2];
    chart.xLabel = argv[3];
    chart.yLabel = argv[4];
    if (argc > 5) chart.subtitle = argv[5];
    chart.lineNote = argc > 6 ? argv[6] : "";
    static const std::array<uint8_t, 3> colours[] = {{31, 119, 180}, {214, 39, 40}, {44, 160, 44}, {148, 103, 189},
                                                     {255, 127, 14}, {23, 190, 207}};
    std::map<std::string, size_t> index;
    std::string line;
    for (int n = 1; std::getline(std::cin, line); ++n) {
        if (line.empty()) continue;
        std::istringstream in(line);
        std::string name;
        svi::render::ChartPoint p;
        if (!(in >> name >> p.x >> p.y)) {
            std::fprintf(stderr, "svi_chart: line %d: expected 'SERIES X Y', got '%s'\n", n, line.c_str());
            return 2;
        }
        auto [it, added] = index.emplace(name, chart.series.size());
        if (added) chart.series.push_back({name, colours[it->second % std::size(colours)], {}, {}, {}});
        chart.series[it->second].points.push_back(p);
        chart.series[it->second].line.push_back(p);
    }
    try {
        svi::render::writeChartPng(argv[1], chart);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "svi_chart: %s\n", e.what());
        return 1;
    }
    return 0;
}
