#include "illumination/light.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "sparse/errors.h"
#include "sparse/number_list.h"

namespace svi::illumination {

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
        double i = sparse::parseNumber(rest.substr(c2 + 1), field, text);
        if (i < 0) throw InputError("", field, "'" + std::string(text) + "': negative intensity");
        l.color = glm::dvec3(i);
        rest = rest.substr(0, c2);
    }
    const auto v = sparse::parseNumbers<3>(rest, field, "X,Y,Z", text);
    l.vector = {v[0], v[1], v[2]};
    if (l.kind == Light::Kind::Directional) {
        // Scaled by the largest component first, so that 1e300,0,0 does not
        // overflow to an infinite length and normalise to zero.
        const double m = std::max({std::abs(v[0]), std::abs(v[1]), std::abs(v[2])});
        if (!(m > 0)) throw InputError("", field, "'" + std::string(text) + "': direction is the zero vector");
        l.vector /= m;
        l.vector /= std::sqrt(l.vector.x * l.vector.x + l.vector.y * l.vector.y + l.vector.z * l.vector.z);
    } else if (std::max({std::abs(v[0]), std::abs(v[1]), std::abs(v[2])}) > sparse::kMaxWorldCoordinate) {
        throw InputError("", field,
                         "'" + std::string(text) + "': a coordinate of the point light is beyond " +
                             sparse::kMaxWorldCoordinateText);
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
