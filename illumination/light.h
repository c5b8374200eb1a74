// Lights and material of the lit techniques, in world space.
#pragma once

#include <glm/vec3.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace svi::illumination {

struct Light {
    enum class Kind { Directional, Point };
    Kind kind = Kind::Directional;
    glm::dvec3 vector{0, -1, 0};  // directional: the direction light travels (unit); point: world position
    glm::dvec3 color{1, 1, 1};    // intensity L_l per channel
};

/// Parses "dir:X,Y,Z" or "point:X,Y,Z", optionally followed by ":I" (a grey
/// intensity). Throws InputError naming `field` and the text.
Light parseLight(std::string_view text, const std::string& field = "--light");
std::string describe(const Light&);

/// Blinn-Phong coefficients (survey eq. 7-9): ambient, diffuse, specular, exponent.
struct Material {
    double ka = 0.25, kd = 0.75, ks = 0.35, shininess = 32;
};

}  // namespace svi::illumination
