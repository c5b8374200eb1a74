#include "illumination/light.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include "sparse/errors.h"
#include "sparse/number_list.h"

namespace svi::illumination {

Light parseLight(std::string_view text, const std::string& field) {
    const std::string usage =
        " (expected dir:X,Y,Z, point:X,Y,Z, cone:X,Y,Z:DEGREES or sphere:X,Y,Z:RADIUS, optionally :INTENSITY)";
    const std::string quoted = "'" + std::string(text) + "'";
    // kind, X,Y,Z, then the area lights' extent, then the intensity.
    std::vector<std::string_view> parts;
    for (size_t at = 0;;) {
        const size_t c = text.find(':', at);
        parts.push_back(text.substr(at, c == std::string_view::npos ? std::string_view::npos : c - at));
        if (c == std::string_view::npos) break;
        at = c + 1;
    }
    Light l;
    const std::string_view kind = parts[0];
    const bool area = kind == "cone" || kind == "sphere";
    if (kind == "dir" || kind == "cone") l.kind = Light::Kind::Directional;
    else if (kind == "point" || kind == "sphere") l.kind = Light::Kind::Point;
    else if (parts.size() == 1) throw InputError("", field, quoted + usage);
    else throw InputError("", field, quoted + ": unknown light kind '" + std::string(kind) + "'" + usage);
    const size_t fields = area ? 3 : 2;
    if (parts.size() < fields || parts.size() > fields + 1)
        throw InputError("", field, quoted + (parts.size() < fields ? ": the " + std::string(kind) + " light's extent is missing" : "") + usage);
    if (parts.size() == fields + 1) {
        const double i = sparse::parseNumber(parts[fields], field, text);
        if (i < 0) throw InputError("", field, quoted + ": negative intensity");
        l.color = glm::dvec3(i);
    }
    const auto v = sparse::parseNumbers<3>(parts[1], field, "X,Y,Z", text);
    l.vector = {v[0], v[1], v[2]};
    if (l.kind == Light::Kind::Directional) {
        // Scaled by the largest component first, so that 1e300,0,0 does not
        // overflow to an infinite length and normalise to zero.
        const double m = std::max({std::abs(v[0]), std::abs(v[1]), std::abs(v[2])});
        if (!(m > 0)) throw InputError("", field, quoted + ": direction is the zero vector");
        l.vector /= m;
        l.vector /= std::sqrt(l.vector.x * l.vector.x + l.vector.y * l.vector.y + l.vector.z * l.vector.z);
    } else if (std::max({std::abs(v[0]), std::abs(v[1]), std::abs(v[2])}) > sparse::kMaxWorldCoordinate) {
        throw InputError("", field,
                         quoted + ": a coordinate of the point light is beyond " + sparse::kMaxWorldCoordinateText);
    }
    if (area) {
        const double s = sparse::parseNumber(parts[2], field, text);
        if (kind == "cone") {
            if (!(s > 0 && s <= 90)) throw InputError("", field, quoted + ": the cone's half-angle must be in (0, 90] degrees");
            l.spread = s * std::numbers::pi / 180;
        } else {
            if (!(s > 0 && s <= sparse::kMaxWorldCoordinate))
                throw InputError("", field, quoted + ": the sphere's radius must be positive and not beyond " +
                                                 sparse::kMaxWorldCoordinateText);
            l.spread = s;
        }
    }
    return l;
}

std::string describe(const Light& l) {
    std::ostringstream o;
    const bool directional = l.kind == Light::Kind::Directional;
    if (l.spread > 0) o << (directional ? "cone:" : "sphere:");
    else o << (directional ? "dir:" : "point:");
    o << l.vector.x << "," << l.vector.y << "," << l.vector.z;
    if (l.spread > 0) o << ":" << (directional ? l.spread * 180 / std::numbers::pi : l.spread);
    if (l.color != glm::dvec3(1)) o << ":" << l.color.x;
    return o.str();
}

}  // namespace svi::illumination
