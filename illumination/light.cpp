#include "illumination/light.h"

#include <charconv>
#include <cmath>
#include <sstream>

#include "sparse/errors.h"

namespace svi::illumination {

namespace {
double number(std::string_view s, std::string_view whole, const std::string& field) {
    double v = 0;
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || p != s.data() + s.size() || !std::isfinite(v))
        throw InputError("", field, "'" + std::string(whole) + "': '" + std::string(s) + "' is not a number");
    return v;
}
}  // namespace

Light parseLight(std::string_view text, const std::string& field) {
    const std::string usage = " (expected dir:X,Y,Z or point:X,Y,Z, optionally :INTENSITY)";
    Light l;
    auto colon = text.find(':');
    if (colon == std::string_view::npos) throw InputError("", field, "'" + std::string(text) + "'" + usage);
    std::string_view kind = text.substr(0, colon), rest = text.substr(colon + 1);
    if (kind == "dir") l.kind = Light::Kind::Directional;
    else if (kind == "point") l.kind = Light::Kind::Point;
    else throw InputError("", field, "'" + std::string(text) + "': unknown light kind '" + std::string(kind) + "'" + usage);
    if (auto c2 = rest.find(':'); c2 != std::string_view::npos) {
        double i = number(rest.substr(c2 + 1), text, field);
        if (i < 0) throw InputError("", field, "'" + std::string(text) + "': negative intensity");
        l.color = glm::dvec3(i);
        rest = rest.substr(0, c2);
    }
    double v[3];
    for (int a = 0; a < 3; ++a) {
        auto comma = rest.find(',');
        if ((a < 2) != (comma != std::string_view::npos))
            throw InputError("", field, "'" + std::string(text) + "': needs three comma-separated numbers" + usage);
        v[a] = number(rest.substr(0, comma), text, field);
        rest = a < 2 ? rest.substr(comma + 1) : std::string_view{};
    }
    l.vector = {v[0], v[1], v[2]};
    if (l.kind == Light::Kind::Directional) {
        double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        if (!(len > 0)) throw InputError("", field, "'" + std::string(text) + "': direction is the zero vector");
        l.vector /= len;
    }
    return l;
}

std::string describe(const Light& l) {
    std::ostringstream o;
    o << (l.kind == Light::Kind::Directional ? "dir:" : "point:") << l.vector.x << "," << l.vector.y << "," << l.vector.z;
    if (l.color != glm::dvec3(1)) o << ":" << l.color.x;
    return o.str();
}

}  // namespace svi::illumination
