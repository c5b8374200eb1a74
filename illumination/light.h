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
    /// An area light's extent (0: none): directional, the half-angle in
    /// radians of the cone of directions it arrives from (a distant disc, as
    /// the sun); point, the radius of the sphere it is, in world units. The
    /// intensity is spread evenly over the directions the light subtends, so
    /// a small extent gives the directional or point light's image.
    double spread = 0;
};

/// Parses "dir:X,Y,Z", "point:X,Y,Z", "cone:X,Y,Z:DEGREES" (a directional
/// area light: the half-angle in (0, 90]) or "sphere:X,Y,Z:RADIUS" (a point
/// area light: the radius > 0), each optionally followed by ":I" (a grey
/// intensity). Throws InputError naming `field` and the text.
Light parseLight(std::string_view text, const std::string& field = "--light");
std::string describe(const Light&);

/// Blinn-Phong coefficients (survey eq. 7-9): ambient, diffuse, specular, exponent.
struct Material {
    double ka = 0.25, kd = 0.75, ks = 0.35, shininess = 32;
};

}  // namespace svi::illumination
