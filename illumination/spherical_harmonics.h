// Real spherical harmonics for sh's visibility and lights (Kronander et al.
// 2012, survey section 4.5), host side: the basis, lat-long environment maps
// and the procedural sky, and their projection. The shader side of the basis
// is shaders/sh_common.glsl (the same polynomials).
//
// Basis: orthonormal real SH in Sloan's order, k = l(l + 1) + m for band
// l = 0..3 (the option --sh-bands counts bands: 2 to 4, 4 to 16
// coefficients). A function f on the sphere is f_k = ∫ f Y_k dω and
// ∫ f g dω = Σ_k f_k g_k for band-limited f, g.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>
#include <glm/vec3.hpp>

namespace svi::illumination::sh {

constexpr uint32_t kMaxBands = 4, kMaxCoefficients = kMaxBands * kMaxBands;
using Coefficients = std::array<double, kMaxCoefficients>;

/// Y_k(w) for the unit vector w, all 16 (the first bands² count).
Coefficients basis(const glm::dvec3& w);

/// The band of coefficient k: l with l(l + 1) - l <= k <= l(l + 1) + l.
constexpr uint32_t bandOf(uint32_t k) { return k < 1 ? 0 : k < 4 ? 1 : k < 9 ? 2 : 3; }

/// A light spread evenly over the cone of directions within angle θ of d,
/// cos θ = c, has the coefficients f_l(c) Y_k(d) per unit intensity (Funk
/// and Hecke: band l scales by the cap's mean of the Legendre polynomial
/// P_l, f_l = ∫_c^1 P_l(t) dt / (1 - c)): 1, (1 + c)/2, c (1 + c)/2,
/// (5c² - 1)(1 + c)/8. At c = 1 (a delta) all are 1; at c = -1 (the whole
/// sphere) all but f_0 are 0. shaders/techniques/sh.glsl has the same.
std::array<double, kMaxBands> capBandFactors(double c);

/// Radiance arriving from every direction, as a lat-long map with +y up:
/// texel (i, j), row j = 0 at the top, is the direction of polar angle
/// θ = π (j + 1/2) / H from +y and azimuth φ = 2π (i + 1/2) / W from +x
/// towards +z: w = (sin θ cos φ, cos θ, sin θ sin φ). Linear RGB.
struct Environment {
    uint32_t width = 0, height = 0;
    std::vector<glm::vec3> texels;  // row-major, row 0 at the top
    std::string name;               // "sky", or the file it was read from
    /// The nearest texel's radiance in direction w.
    glm::dvec3 radiance(const glm::dvec3& w) const;
};

/// The procedural sky used where no map is given: a zenith blue brightening
/// to a white horizon, a dim brown ground below, no sun (low-frequency on
/// purpose: SH at 2-4 bands represents it well).
glm::dvec3 skyRadiance(const glm::dvec3& w);
/// The sky sampled as a 128 x 64 map.
std::shared_ptr<const Environment> proceduralSky();

/// Per channel the coefficients ∫ E Y_k dω, each texel weighted by its solid
/// angle (2π/W)(π/H) sin θ.
std::array<Coefficients, 3> project(const Environment& e);

}  // namespace svi::illumination::sh
