#include "illumination/spherical_harmonics.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace svi::illumination::sh {

std::array<double, kMaxBands> capBandFactors(double c) {
    return {1, (1 + c) / 2, c * (1 + c) / 2, (5 * c * c - 1) * (1 + c) / 8};
}

Coefficients basis(const glm::dvec3& w) {
    const double x = w.x, y = w.y, z = w.z;
    return {0.28209479177387814,
            0.4886025119029199 * y,
            0.4886025119029199 * z,
            0.4886025119029199 * x,
            1.0925484305920792 * x * y,
            1.0925484305920792 * y * z,
            0.31539156525252005 * (3 * z * z - 1),
            1.0925484305920792 * x * z,
            0.5462742152960396 * (x * x - y * y),
            0.5900435899266435 * y * (3 * x * x - y * y),
            2.890611442640554 * x * y * z,
            0.4570457994644658 * y * (5 * z * z - 1),
            0.3731763325901154 * z * (5 * z * z - 3),
            0.4570457994644658 * x * (5 * z * z - 1),
            1.445305721320277 * z * (x * x - y * y),
            0.5900435899266435 * x * (x * x - 3 * y * y)};
}

glm::dvec3 Environment::radiance(const glm::dvec3& w) const {
    const double theta = std::acos(std::clamp(w.y, -1.0, 1.0));
    double phi = std::atan2(w.z, w.x);
    if (phi < 0) phi += 2 * std::numbers::pi;
    const uint32_t i = std::min(width - 1, uint32_t(phi / (2 * std::numbers::pi) * width));
    const uint32_t j = std::min(height - 1, uint32_t(theta / std::numbers::pi * height));
    return glm::dvec3(texels[size_t(j) * width + i]);
}

glm::dvec3 skyRadiance(const glm::dvec3& w) {
    const glm::dvec3 zenith(0.25, 0.45, 1.0), horizon(1.0, 0.97, 0.92), ground(0.22, 0.18, 0.14);
    if (w.y >= 0) return horizon + (zenith - horizon) * std::sqrt(w.y);
    // A short blend below the horizon keeps the map free of a step (ringing).
    const double t = std::min(1.0, -w.y / 0.1);
    return horizon + (ground - horizon) * t;
}

std::shared_ptr<const Environment> proceduralSky() {
    static const std::shared_ptr<const Environment> sky = [] {
        auto e = std::make_shared<Environment>();
        e->width = 128;
        e->height = 64;
        e->name = "sky";
        e->texels.resize(size_t(e->width) * e->height);
        for (uint32_t j = 0; j < e->height; ++j)
            for (uint32_t i = 0; i < e->width; ++i) {
                const double theta = std::numbers::pi * (j + 0.5) / e->height, phi = 2 * std::numbers::pi * (i + 0.5) / e->width;
                const glm::dvec3 w(std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi));
                e->texels[size_t(j) * e->width + i] = glm::vec3(skyRadiance(w));
            }
        return e;
    }();
    return sky;
}

std::array<Coefficients, 3> project(const Environment& e) {
    std::array<Coefficients, 3> c{};
    const double dOmega = (2 * std::numbers::pi / e.width) * (std::numbers::pi / e.height);
    for (uint32_t j = 0; j < e.height; ++j) {
        const double theta = std::numbers::pi * (j + 0.5) / e.height, st = std::sin(theta);
        for (uint32_t i = 0; i < e.width; ++i) {
            const double phi = 2 * std::numbers::pi * (i + 0.5) / e.width;
            const Coefficients y = basis({st * std::cos(phi), std::cos(theta), st * std::sin(phi)});
            const glm::vec3 L = e.texels[size_t(j) * e.width + i];
            for (uint32_t k = 0; k < kMaxCoefficients; ++k)
                for (int ch = 0; ch < 3; ++ch) c[ch][k] += L[ch] * y[k] * st * dOmega;
        }
    }
    return c;
}

}  // namespace svi::illumination::sh
