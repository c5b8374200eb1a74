#include "render/transfer_function.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <sstream>

#include "sparse/errors.h"
#include "sparse/number_list.h"

namespace svi::render {

using nlohmann::json;

TransferFunction::TransferFunction(std::vector<TfControlPoint> points, const std::string& source) {
    if (points.empty()) throw InputError(source, "points", "a transfer function needs at least one control point");
    for (size_t i = 0; i < points.size(); ++i) {
        const auto& p = points[i];
        std::string field = "points[" + std::to_string(i) + "]";
        if (!std::isfinite(p.value)) throw InputError(source, field + ".value", "not a finite number");
        for (int c = 0; c < 4; ++c)
            if (!(p.rgba[c] >= 0 && p.rgba[c] <= 1))
                throw InputError(source, field + ".rgba", "component " + std::to_string(c) + " = " +
                                                             std::to_string(p.rgba[c]) + " is outside [0, 1]");
    }
    std::stable_sort(points.begin(), points.end(), [](const auto& a, const auto& b) { return a.value < b.value; });
    points_ = std::move(points);
}

glm::dvec4 TransferFunction::evaluate(double f) const {
    // Mirrors transfer() in shaders/common.glsl.
    if (f <= points_.front().value) return points_.front().rgba;
    for (size_t i = 1; i < points_.size(); ++i) {
        double v1 = points_[i].value;
        if (f <= v1) {
            double v0 = points_[i - 1].value;
            double t = v1 > v0 ? (f - v0) / (v1 - v0) : 1.0;
            return glm::mix(points_[i - 1].rgba, points_[i].rgba, t);
        }
    }
    return points_.back().rgba;
}

double TransferFunction::maxOpacity(double lo, double hi) const {
    if (lo > hi) std::swap(lo, hi);
    double m = std::max(evaluate(lo).a, evaluate(hi).a);
    for (const auto& p : points_)
        if (p.value > lo && p.value < hi) m = std::max(m, p.rgba.a);
    return m;
}

namespace {
double num(const json& j, const std::string& file, const std::string& field) {
    if (!j.is_number()) throw InputError(file, field, "expected a number, found " + std::string(j.type_name()));
    return j.get<double>();
}

// ParaView colour map: [{"Name":..., "RGBPoints":[x,r,g,b,...], "Points":[x,a,mid,sharp,...]}]
TransferFunction fromParaView(const json& cm, const std::string& file) {
    const json& rgb = cm.at("RGBPoints");
    if (!rgb.is_array() || rgb.size() < 4 || rgb.size() % 4 != 0)
        throw InputError(file, "RGBPoints", "expected groups of 4 numbers (x, r, g, b)");
    std::vector<TfControlPoint> colour;
    for (size_t i = 0; i < rgb.size(); i += 4) {
        std::string f = "RGBPoints[" + std::to_string(i) + "]";
        colour.push_back({num(rgb[i], file, f), {num(rgb[i + 1], file, f), num(rgb[i + 2], file, f), num(rgb[i + 3], file, f), 0}});
    }
    TransferFunction colours(colour, file);
    std::vector<TfControlPoint> alpha;
    if (cm.contains("Points")) {
        const json& op = cm["Points"];
        if (!op.is_array() || op.size() < 4 || op.size() % 4 != 0)
            throw InputError(file, "Points", "expected groups of 4 numbers (x, opacity, midpoint, sharpness)");
        for (size_t i = 0; i < op.size(); i += 4) {
            std::string f = "Points[" + std::to_string(i) + "]";
            alpha.push_back({num(op[i], file, f), {0, 0, 0, num(op[i + 1], file, f)}});
        }
    } else {
        // No opacity in the file: a ramp from 0 to 1 over the colour range.
        alpha = {{colours.points().front().value, {0, 0, 0, 0}}, {colours.points().back().value, {0, 0, 0, 1}}};
    }
    TransferFunction opacity(alpha, file);
    std::vector<double> xs;
    for (const auto& p : colours.points()) xs.push_back(p.value);
    for (const auto& p : opacity.points()) xs.push_back(p.value);
    std::sort(xs.begin(), xs.end());
    xs.erase(std::unique(xs.begin(), xs.end()), xs.end());
    std::vector<TfControlPoint> merged;
    for (double x : xs) {
        glm::dvec4 c = colours.evaluate(x);
        merged.push_back({x, {c.r, c.g, c.b, opacity.evaluate(x).a}});
    }
    return TransferFunction(merged, file);
}
}  // namespace

TransferFunction TransferFunction::fromJson(const std::string& text, const std::string& file, std::array<double, 2> range) {
    json j;
    try {
        j = json::parse(text);
    } catch (const json::parse_error& e) {
        throw InputError(file, "", std::string("invalid JSON: ") + e.what());
    }
    try {
        if (j.is_array() && !j.empty() && j[0].is_object() && j[0].contains("RGBPoints")) return fromParaView(j[0], file);
        if (j.is_object() && j.contains("RGBPoints")) return fromParaView(j, file);
        if (!j.is_object()) throw InputError(file, "", "expected a JSON object with \"points\" (or a ParaView colour map)");
        if (!j.contains("svi_transfer_function"))
            throw InputError(file, "svi_transfer_function", "missing (the format version, 1)");
        if (j["svi_transfer_function"] != 1)
            throw InputError(file, "svi_transfer_function", "unsupported version " + j["svi_transfer_function"].dump());
        std::string space = j.value("space", "data");
        if (space != "data" && space != "normalized")
            throw InputError(file, "space", "'" + space + "' is neither \"data\" nor \"normalized\"");
        if (!j.contains("points") || !j["points"].is_array() || j["points"].empty())
            throw InputError(file, "points", "expected a non-empty array of {\"value\", \"rgba\"}");
        std::vector<TfControlPoint> pts;
        for (size_t i = 0; i < j["points"].size(); ++i) {
            const json& p = j["points"][i];
            std::string field = "points[" + std::to_string(i) + "]";
            if (!p.is_object() || !p.contains("value") || !p.contains("rgba"))
                throw InputError(file, field, "expected {\"value\": number, \"rgba\": [r, g, b, a]}");
            for (auto it = p.begin(); it != p.end(); ++it)
                if (it.key() != "value" && it.key() != "rgba") throw InputError(file, field + "." + it.key(), "unknown key");
            double v = num(p["value"], file, field + ".value");
            if (space == "normalized") v = range[0] + v * (range[1] - range[0]);
            const json& c = p["rgba"];
            if (!c.is_array() || c.size() != 4) throw InputError(file, field + ".rgba", "expected 4 numbers");
            pts.push_back({v, {num(c[0], file, field + ".rgba"), num(c[1], file, field + ".rgba"),
                               num(c[2], file, field + ".rgba"), num(c[3], file, field + ".rgba")}});
        }
        for (auto it = j.begin(); it != j.end(); ++it)
            if (it.key() != "svi_transfer_function" && it.key() != "space" && it.key() != "points" && it.key() != "name")
                throw InputError(file, it.key(), "unknown key");
        return TransferFunction(pts, file);
    } catch (const json::exception& e) {
        throw InputError(file, "", std::string("unexpected JSON structure: ") + e.what());
    }
}

TransferFunction TransferFunction::load(const std::string& path, std::array<double, 2> range) {
    std::ifstream in(path);
    if (!in) throw InputError(path, "", "cannot open transfer-function file");
    std::stringstream ss;
    ss << in.rdbuf();
    return fromJson(ss.str(), path, range);
}

namespace {
struct Preset {
    const char* name;
    std::vector<TfControlPoint> points;  // over [0, 1] of the value range
};
const std::vector<Preset>& presets() {
    static const std::vector<Preset> p = {
        {"grayscale", {{0.0, {0, 0, 0, 0}}, {1.0, {1, 1, 1, 0.25}}}},
        {"ct-bone",
         {{0.0, {0, 0, 0, 0}}, {0.35, {0.55, 0.25, 0.15, 0}}, {0.5, {0.9, 0.75, 0.55, 0.15}},
          {0.75, {1.0, 0.95, 0.85, 0.7}}, {1.0, {1, 1, 1, 0.95}}}},
        {"ct-soft",
         {{0.0, {0, 0, 0, 0}}, {0.12, {0.6, 0.25, 0.2, 0}}, {0.25, {0.85, 0.45, 0.35, 0.03}},
          {0.45, {0.95, 0.7, 0.55, 0.08}}, {0.7, {1.0, 0.92, 0.85, 0.5}}, {1.0, {1, 1, 1, 0.8}}}},
        {"mri",
         {{0.0, {0, 0, 0, 0}}, {0.1, {0.3, 0.2, 0.2, 0}}, {0.3, {0.7, 0.55, 0.5, 0.03}},
          {0.6, {0.95, 0.85, 0.75, 0.15}}, {1.0, {1, 1, 1, 0.4}}}},
        // MRI heads (T1): an opaque skin surface from the scalp's signal, so
        // gradient shading shows the face; deeper, brighter tissue stays behind it.
        {"mri-skin",
         {{0.0, {0, 0, 0, 0}}, {0.14, {0.9, 0.7, 0.6, 0}}, {0.24, {0.92, 0.75, 0.65, 0.35}},
          {0.5, {0.95, 0.85, 0.78, 0.6}}, {1.0, {1, 0.95, 0.9, 0.8}}}},
        // Simulated densities (fuel injection, electron density): black-body
        // colours, dim red where thin, yellow-white and denser where high.
        {"fire",
         {{0.0, {0, 0, 0, 0}}, {0.1, {0.5, 0.05, 0.02, 0}}, {0.3, {0.85, 0.2, 0.05, 0.05}},
          {0.6, {1.0, 0.6, 0.1, 0.25}}, {1.0, {1, 1, 0.8, 0.7}}}},
        {"cloud", {{0.0, {1, 1, 1, 0}}, {0.02, {0.92, 0.94, 1.0, 0.004}}, {1.0, {1, 1, 1, 0.12}}}},
        // For the built-in phantom scene (sparse/scenes.cpp, values over
        // [0, 250]): faint skin (50), a barely visible brain (100) whose
        // opacity is flat over its ripple so gradient shading shows no
        // speckle, blood-filled ventricles (140), an opaque bone skull (200)
        // reaching full opacity within its edge so that shading comes from
        // the surface and not from the flat inside, gold metal clips (250).
        {"phantom",
         {{0.0, {0, 0, 0, 0}}, {0.08, {0.95, 0.75, 0.6, 0}}, {0.2, {0.95, 0.75, 0.6, 0.03}},
          {0.28, {0.95, 0.75, 0.6, 0}}, {0.34, {0.8, 0.7, 0.75, 0}}, {0.37, {0.8, 0.7, 0.75, 0.003}},
          {0.43, {0.8, 0.7, 0.75, 0.003}}, {0.47, {0.8, 0.7, 0.75, 0}}, {0.51, {0.8, 0.1, 0.06, 0}},
          {0.54, {0.8, 0.1, 0.06, 0.2}}, {0.59, {0.8, 0.1, 0.06, 0.2}}, {0.64, {0.95, 0.92, 0.85, 0}},
          {0.74, {0.95, 0.92, 0.85, 0.95}}, {0.88, {0.95, 0.92, 0.85, 0.95}}, {0.92, {1, 0.75, 0.15, 0.3}},
          {0.97, {1, 0.75, 0.15, 0.95}}, {1.0, {1, 0.75, 0.15, 0.95}}}},
    };
    return p;
}
}  // namespace

std::vector<std::string> TransferFunction::presetNames() {
    std::vector<std::string> n;
    for (const auto& p : presets()) n.push_back(p.name);
    return n;
}

TransferFunction TransferFunction::preset(const std::string& name, std::array<double, 2> range) {
    for (const auto& p : presets()) {
        if (name != p.name) continue;
        std::vector<TfControlPoint> pts = p.points;
        double span = range[1] > range[0] ? range[1] - range[0] : 1.0;
        for (auto& c : pts) c.value = range[0] + c.value * span;
        return TransferFunction(pts, "preset " + name);
    }
    std::string names;
    for (const auto& n : presetNames()) names += (names.empty() ? "" : ", ") + n;
    throw InputError("", "--tf", "'" + name + "' is neither a preset (" + names + ") nor a .json file");
}

TransferFunction TransferFunction::medium(double sigmaA, double sigmaS, std::array<double, 2> range) {
    for (double s : {sigmaA, sigmaS})
        if (!(s >= 0 && s <= 1e6)) throw InputError("", "--tf", "medium coefficients must be in [0, 1e6]");
    if (!(sigmaA + sigmaS > 0)) throw InputError("", "--tf", "medium: sigma_a + sigma_s must be above 0");
    const double k = sigmaA + sigmaS, albedo = sigmaS / k, hi = range[1];
    // alpha is the opacity of one delta_ref: 1 - exp(-sigma_t delta_ref) =
    // 1 - exp(-k v). Piecewise linear on 256 intervals, it is within
    // (k h)^2 / 8 of the curve, h the interval (docs/transfer-function.md).
    std::vector<TfControlPoint> pts;
    const int n = hi > 0 ? 256 : 0;
    for (int i = 0; i <= n; ++i) {
        const double v = n ? hi * i / n : 0.0;
        pts.push_back({v, {albedo, albedo, albedo, 1 - std::exp(-k * v)}});
    }
    char name[96];
    std::snprintf(name, sizeof name, "medium sigma_a %g, sigma_s %g", sigmaA, sigmaS);
    return TransferFunction(pts, name);
}

TransferFunction TransferFunction::fromArgument(const std::string& arg, std::array<double, 2> range) {
    for (const auto& n : presetNames())
        if (n == arg) return preset(arg, range);
    if (arg.rfind("medium:", 0) == 0) {
        const std::string list = arg.substr(7);
        const auto comma = list.find(',');
        if (comma == std::string::npos || list.find(',', comma + 1) != std::string::npos)
            throw InputError("", "--tf", "medium takes two coefficients, medium:SIGMA_A,SIGMA_S (got '" + arg + "')");
        return medium(sparse::parseNumber(list.substr(0, comma), "--tf"), sparse::parseNumber(list.substr(comma + 1), "--tf"),
                      range);
    }
    if (arg.size() > 5 && arg.substr(arg.size() - 5) == ".json") return load(arg, range);
    return preset(arg, range);  // throws, listing the presets
}

std::string TransferFunction::toJson() const {
    json j;
    j["svi_transfer_function"] = 1;
    j["space"] = "data";
    j["points"] = json::array();
    for (const auto& p : points_) j["points"].push_back({{"value", p.value}, {"rgba", {p.rgba.r, p.rgba.g, p.rgba.b, p.rgba.a}}});
    return j.dump(2);
}

}  // namespace svi::render
