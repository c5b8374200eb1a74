#include "model_reference.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <glm/glm.hpp>
#include <limits>
#include <numbers>

// Data members only: the scene is read from these, nothing in them is called
// but accessors.
#include "render/renderer.h"
#include "illumination/spherical_harmonics.h"
#include "render/transfer_function.h"
#include "sparse/types.h"

namespace svi::reference {

namespace {

constexpr double kAlphaMax = 1 - 1e-6;   // α clamp: σt stays finite
constexpr double kMinGradient = 1e-4;    // |∇α|·Δref at or below: no normal

// The transfer function at f: piecewise linear between control points sorted
// by value, constant beyond the first and the last.
glm::dvec4 transfer(const std::vector<ControlPoint>& tf, double f) {
    if (f <= tf.front().value) return tf.front().rgba;
    if (f >= tf.back().value) return tf.back().rgba;
    size_t i = 1;
    while (tf[i].value < f) ++i;
    const auto &a = tf[i - 1], &b = tf[i];
    if (b.value == a.value) return b.rgba;
    const double t = (f - a.value) / (b.value - a.value);
    return a.rgba * (1 - t) + b.rgba * t;
}

}  // namespace

glm::dvec3 opacityDifferences(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level,
                              const glm::dvec3& p, double h) {
    glm::dvec3 d;
    for (int a = 0; a < 3; ++a) {
        glm::dvec3 e(0.0);
        e[a] = h;
        d[a] = transfer(tf, volume.field(level, p + e)).a - transfer(tf, volume.field(level, p - e)).a;
    }
    return d;
}

namespace {

// The ray's parameter interval inside the index box [-1/2, dims - 1/2] (the
// voxel cells), with the ray mapped into index space: q(t) = q0 + t dq.
bool clip(const glm::dvec3& q0, const glm::dvec3& dq, const sparse::Dims& dims, double& t0, double& t1) {
    t0 = 0;
    t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        const double lo = -0.5, hi = double(dims[a]) - 0.5;
        if (dq[a] == 0) {
            if (q0[a] < lo || q0[a] > hi) return false;
            continue;
        }
        const double ta = (lo - q0[a]) / dq[a], tb = (hi - q0[a]) / dq[a];
        t0 = std::max(t0, std::min(ta, tb));
        t1 = std::min(t1, std::max(ta, tb));
    }
    return t0 < t1;
}

}  // namespace

DenseLevels::DenseLevels(const sparse::Store& store) : info_(store.info()) {
    const uint32_t B = info_.brickSize;
    const size_t voxelBytes = sparse::bytesOf(info_.type);
    std::vector<std::byte> buf(size_t(B) * B * B * voxelBytes);
    for (uint32_t level = 0; level < info_.levels.size(); ++level) {
        const auto& lv = info_.levels[level];
        auto& d = voxels_.emplace_back(lv.dims[0] * lv.dims[1] * lv.dims[2]);
        for (uint32_t bz = 0; bz < lv.bricks[2]; ++bz)
            for (uint32_t by = 0; by < lv.bricks[1]; ++by)
                for (uint32_t bx = 0; bx < lv.bricks[0]; ++bx) {
                    store.read({level, bx, by, bz}, buf);
                    for (uint32_t k = 0; k < B; ++k)
                        for (uint32_t j = 0; j < B; ++j)
                            for (uint32_t i = 0; i < B; ++i) {
                                const uint64_t x = uint64_t(bx) * B + i, y = uint64_t(by) * B + j,
                                               z = uint64_t(bz) * B + k;
                                if (x < lv.dims[0] && y < lv.dims[1] && z < lv.dims[2])
                                    d[x + lv.dims[0] * (y + lv.dims[1] * z)] =
                                        sparse::valueAt(info_.type, buf.data(), i + B * (j + B * size_t(k)));
                            }
                }
    }
}

double DenseLevels::at(uint32_t m, int64_t x, int64_t y, int64_t z) const {
    const auto& d = info_.levels[m].dims;
    x = std::clamp<int64_t>(x, 0, int64_t(d[0]) - 1);
    y = std::clamp<int64_t>(y, 0, int64_t(d[1]) - 1);
    z = std::clamp<int64_t>(z, 0, int64_t(d[2]) - 1);
    return voxels_[m][size_t(x) + d[0] * (size_t(y) + d[1] * size_t(z))];
}

namespace {
// The sampling rule of docs/rendering.md on the voxels v of level m (dims
// `lv`) of a volume of level-0 dims `d0`.
double interpolate(const std::vector<double>& v, const sparse::Dims& lv, const sparse::Dims& d0, uint32_t m,
                   const glm::dvec3& p) {
    const double s = std::ldexp(1.0, int(m));
    glm::dvec3 q;
    for (int a = 0; a < 3; ++a) {
        const double p0 = std::clamp(p[a], 0.0, double(d0[a]) - 1);
        q[a] = std::clamp((p0 - (s - 1) / 2) / s, 0.0, double(lv[a]) - 1);
    }
    auto at = [&](int64_t x, int64_t y, int64_t z) {
        x = std::clamp<int64_t>(x, 0, int64_t(lv[0]) - 1);
        y = std::clamp<int64_t>(y, 0, int64_t(lv[1]) - 1);
        z = std::clamp<int64_t>(z, 0, int64_t(lv[2]) - 1);
        return v[size_t(x) + lv[0] * (size_t(y) + lv[1] * size_t(z))];
    };
    const glm::dvec3 f = glm::floor(q), t = q - f;
    const int64_t x = int64_t(f.x), y = int64_t(f.y), z = int64_t(f.z);
    double r = 0;
    for (int c = 0; c < 8; ++c) {
        const int dx = c & 1, dy = (c >> 1) & 1, dz = c >> 2;
        const double w = (dx ? t.x : 1 - t.x) * (dy ? t.y : 1 - t.y) * (dz ? t.z : 1 - t.z);
        if (w != 0) r += w * at(x + dx, y + dy, z + dz);
    }
    return r;
}
}  // namespace

double DenseLevels::field(uint32_t m, const glm::dvec3& p) const {
    return interpolate(voxels_[m], info_.levels[m].dims, info_.dims, m, p);
}

IndexToWorld IndexToWorld::of(const sparse::StoreInfo& info) {
    IndexToWorld m;
    for (int a = 0; a < 3; ++a) {
        // Column a: the world step of one voxel along index axis a.
        m.A[a] = info.spacing[a] * glm::dvec3(info.axes[a][0], info.axes[a][1], info.axes[a][2]);
        m.origin[a] = info.origin[a];
    }
    return m;
}

std::vector<ControlPoint> controlPoints(const render::TransferFunction& tf) {
    std::vector<ControlPoint> points;
    for (const auto& p : tf.points()) points.push_back({p.value, p.rgba});
    return points;
}

ShModel shModelOf(const illumination::TechniqueParams& tp) {
    const illumination::ShParams& p = tp.sh;
    ShModel m;
    m.bands = p.bands;
    m.radius = p.radius;
    m.step = p.step;
    m.directions = p.directions;
    m.spacing = p.spacing;
    if (tp.environment) {
        m.envWidth = tp.environment->width;
        m.envHeight = tp.environment->height;
        for (const auto& t : tp.environment->texels) m.environment.push_back(glm::dvec3(t));
    }
    return m;
}

Scene sceneOf(const render::TransferFunction& tf, const render::FrameSettings& fs, uint32_t level,
              Integration integration) {
    Scene s;
    s.orthographic = fs.camera.projection == render::Projection::Orthographic;
    s.eye = fs.camera.eye;
    s.target = fs.camera.target;
    s.up = fs.camera.up;
    s.vfovDegrees = fs.camera.vfovDegrees;
    s.orthoHeight = fs.camera.orthoHeight;
    s.width = fs.width;
    s.height = fs.height;
    s.tf = controlPoints(tf);
    std::stable_sort(s.tf.begin(), s.tf.end(), [](const auto& a, const auto& b) { return a.value < b.value; });
    const std::string technique(fs.technique->name());
    s.shading = technique == "phong" ? Shading::BlinnPhong
                : technique == "lao" ? Shading::AmbientOcclusion
                : technique == "pwi" ? Shading::Shadowed
                : technique == "sh"  ? Shading::ShVisibility
                                     : Shading::Emission;
    if (technique != "phong" && technique != "ea" && technique != "lao" && technique != "pwi" && technique != "sh")
        std::fprintf(stderr, "reference: no model for %s\n", technique.c_str());
    const auto& ao = fs.params.ao;
    s.ao = {ao.radius, ao.offset, ao.step, ao.directions, ao.dirac, ao.spacing, ao.far, ao.farLevel};
    if (technique == "sh" && fs.params.sh.global) std::fprintf(stderr, "reference: the sh image model is local visibility\n");
    s.sh = shModelOf(fs.params);
    for (const auto& l : fs.lights)
        s.lights.push_back({l.kind == illumination::Light::Kind::Directional, l.vector, l.color, l.spread});
    s.ka = fs.material.ka;
    s.kd = fs.material.kd;
    s.ks = fs.material.ks;
    s.shininess = fs.material.shininess;
    s.voxelGradient = technique == "phong" && fs.params.phong.voxelGradient;
    s.ambient = fs.ambient;
    s.phaseG = fs.params.phaseG;
    s.scatter = fs.params.pwi.scatter;
    s.level = level;
    s.integration = integration;
    s.stepDeltaRef = fs.stepVoxels;
    return s;
}

std::vector<glm::dvec3> sphericalFibonacci(uint32_t n) {
    std::vector<glm::dvec3> d;
    const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
    for (uint32_t i = 0; i < n; ++i) {
        const double z = 1 - (2.0 * i + 1) / n, r = std::sqrt(1 - z * z);
        d.push_back({r * std::cos(golden * i), r * std::sin(golden * i), z});
    }
    return d;
}

double ambientOcclusion(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level,
                        const glm::dvec3& p, const AoModel& ao, double j) {
    const auto& info = volume.info();
    const double deltaRef = *std::min_element(info.spacing.begin(), info.spacing.end());
    const glm::dmat3 toIndex = glm::inverse(IndexToWorld::of(info).A);
    const double a = ao.offset * deltaRef, R = ao.radius * deltaRef, dt = ao.step * deltaRef;
    // The stretches of each ray: [a, D] through `level`, then [D, R] through the far level.
    struct Stretch {
        double from, to, step;
        uint32_t level;
    };
    std::vector<Stretch> stretches;
    if (ao.far > 0) {
        const double D = ao.far * deltaRef;
        stretches = {{a, D, dt, level}, {D, R, dt * std::ldexp(1.0, int(ao.farLevel)), ao.farLevel}};
    } else {
        stretches = {{a, R, dt, level}};
    }
    double sum = 0;
    for (const auto& w : sphericalFibonacci(ao.directions)) {
        const glm::dvec3 dq = toIndex * w;
        double T = 1, lit = 0;
        for (const auto& st : stretches) {
            const uint64_t segments = uint64_t(std::ceil((st.to - st.from) / st.step - 1e-9));
            for (uint64_t k = 0; k < segments; ++k) {
                const double s0 = st.from + double(k) * st.step, seg = std::min(st.step, st.to - s0);
                const glm::dvec3 q = p + (s0 + j * seg) * dq;
                bool inside = true;
                for (int c = 0; c < 3; ++c) inside = inside && q[c] >= -0.5 && q[c] <= double(info.dims[c]) - 0.5;
                const double alpha = inside ? transfer(tf, volume.field(st.level, q)).a : 0.0;
                const double sigma = -std::log(1 - std::min(alpha, kAlphaMax)) / deltaRef;
                const double tr = std::exp(-sigma * seg);
                lit += sigma > 0 ? T * (1 - tr) / sigma : T * seg;
                T *= tr;
            }
        }
        sum += ao.dirac ? T : lit / (R - a);
    }
    return sum / ao.directions;
}

std::vector<double> shBasis(uint32_t bands, const glm::dvec3& w) {
    const double theta = std::acos(std::clamp(w.z, -1.0, 1.0)), phi = std::atan2(w.y, w.x);
    std::vector<double> y;
    for (int l = 0; l < int(bands); ++l)
        for (int m = -l; m <= l; ++m) {
            const int am = std::abs(m);
            double ratio = 1;  // (l - |m|)! / (l + |m|)!
            for (int i = l - am + 1; i <= l + am; ++i) ratio /= i;
            const double K = std::sqrt((2 * l + 1) / (4 * std::numbers::pi) * ratio);
            const double P = std::assoc_legendre(unsigned(l), unsigned(am), std::cos(theta));
            y.push_back(m == 0 ? K * P
                        : m > 0 ? std::sqrt(2.0) * K * std::cos(m * phi) * P
                                : std::sqrt(2.0) * K * std::sin(am * phi) * P);
        }
    return y;
}

std::vector<double> localTransmittances(const DenseLevels& volume, const std::vector<ControlPoint>& tf,
                                        uint32_t level, const glm::dvec3& p, const ShModel& sh, double j) {
    const auto dirs = sphericalFibonacci(sh.directions);
    return localTransmittances(volume, tf, level, std::vector<glm::dvec3>(dirs.size(), p), sh, j);
}

std::vector<double> localTransmittances(const DenseLevels& volume, const std::vector<ControlPoint>& tf,
                                        uint32_t level, const std::vector<glm::dvec3>& starts, const ShModel& sh, double j) {
    const auto& info = volume.info();
    const double deltaRef = *std::min_element(info.spacing.begin(), info.spacing.end());
    const glm::dmat3 toIndex = glm::inverse(IndexToWorld::of(info).A);
    const double R = sh.radius * deltaRef, dt = sh.step * deltaRef;
    const uint64_t segments = uint64_t(std::ceil(R / dt - 1e-9));
    const auto dirs = sphericalFibonacci(sh.directions);
    std::vector<double> T;
    for (size_t i = 0; i < dirs.size(); ++i) {
        const glm::dvec3 dq = toIndex * dirs[i], p = starts[i];
        double tau = 0;
        for (uint64_t k = 0; k < segments; ++k) {
            const double s0 = double(k) * dt, seg = std::min(dt, R - s0);
            const glm::dvec3 q = p + (s0 + j * seg) * dq;
            bool inside = true;
            for (int c = 0; c < 3; ++c) inside = inside && q[c] >= -0.5 && q[c] <= double(info.dims[c]) - 0.5;
            const double alpha = inside ? transfer(tf, volume.field(level, q)).a : 0.0;
            tau += -std::log(1 - std::min(alpha, kAlphaMax)) / deltaRef * seg;
        }
        T.push_back(std::exp(-tau));
    }
    return T;
}

namespace {
uint32_t pcg(uint32_t v) {
    v = v * 747796405u + 2891336453u;
    const uint32_t w = ((v >> ((v >> 28u) + 4u)) ^ v) * 277803737u;
    return (w >> 22u) ^ w;
}
}  // namespace

std::vector<double> shTexelCoefficients(const DenseLevels& volume, const std::vector<ControlPoint>& tf,
                                        uint32_t level, uint32_t fieldLevel, const glm::dvec3& v, const ShModel& sh) {
    const auto& lv = volume.info().levels[level].dims;
    const double m = std::ldexp(1.0, int(level)), s = sh.spacing;
    const uint32_t seed = pcg(uint32_t(v.x) + 7919u * uint32_t(v.z) + 104729u * uint32_t(v.y) + 15485863u * level);
    std::vector<glm::dvec3> starts;
    for (uint32_t d = 0; d < sh.directions; ++d) {
        glm::dvec3 q = v;
        if (sh.spacing > 1)
            for (int a = 0; a < 3; ++a) {
                const double h = double(pcg(seed + 3 * d + a) >> 8) / 16777216.0;
                q[a] = std::clamp(v[a] + s * (h - 0.5), 0.0, double(lv[a]) - 1);
            }
        starts.push_back(m * q + (m - 1) / 2);
    }
    const glm::dvec3 f = glm::floor(v);
    return shProject(sh, localTransmittances(volume, tf, fieldLevel, starts, sh,
                                             voxelJitter(int64_t(f.x), int64_t(f.y), int64_t(f.z), level)));
}

std::vector<double> shProject(const ShModel& sh, const std::vector<double>& T) {
    const auto dirs = sphericalFibonacci(sh.directions);
    std::vector<double> v(sh.bands * sh.bands, 0.0);
    for (size_t i = 0; i < dirs.size(); ++i) {
        const auto y = shBasis(sh.bands, dirs[i]);
        for (size_t k = 0; k < v.size(); ++k) v[k] += 4 * std::numbers::pi / dirs.size() * T[i] * y[k];
    }
    return v;
}

namespace {
// The map's texel (i, j) direction and solid angle (docs/rendering.md, "sh").
glm::dvec3 envDirection(const ShModel& sh, uint32_t i, uint32_t j, double& dOmega) {
    const double theta = std::numbers::pi * (j + 0.5) / sh.envHeight, phi = 2 * std::numbers::pi * (i + 0.5) / sh.envWidth;
    dOmega = (2 * std::numbers::pi / sh.envWidth) * (std::numbers::pi / sh.envHeight) * std::sin(theta);
    return {std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi)};
}
}  // namespace

double capBandFactor(uint32_t l, double c) {
    auto legendre = [l](double t) {
        double p0 = 1, p1 = t;  // (n + 1) P_{n+1} = (2n + 1) t P_n - n P_{n-1}
        if (l == 0) return p0;
        for (uint32_t n = 1; n < l; ++n) {
            const double p2 = ((2.0 * n + 1) * t * p1 - n * p0) / (n + 1);
            p0 = p1;
            p1 = p2;
        }
        return p1;
    };
    if (c >= 1) return 1;
    const int n = 256;  // even: Simpson's rule, exact for these polynomials but for rounding
    const double h = (1 - c) / n;
    double sum = legendre(c) + legendre(1.0);
    for (int i = 1; i < n; ++i) sum += (i % 2 ? 4 : 2) * legendre(c + i * h);
    return sum * h / 3 / (1 - c);
}

std::vector<glm::dvec3> shLight(const ShModel& sh, const std::vector<Light>& lights, double ka, const glm::dvec3& La) {
    std::vector<glm::dvec3> L(sh.bands * sh.bands, glm::dvec3(0.0));
    if (sh.environment.empty()) {
        L[0] = ka * La * std::sqrt(4 * std::numbers::pi);
    } else {
        for (uint32_t j = 0; j < sh.envHeight; ++j)
            for (uint32_t i = 0; i < sh.envWidth; ++i) {
                double dOmega;
                const auto y = shBasis(sh.bands, envDirection(sh, i, j, dOmega));
                for (size_t k = 0; k < L.size(); ++k) L[k] += sh.environment[j * sh.envWidth + i] * y[k] * dOmega;
            }
    }
    for (const auto& l : lights) {
        if (!l.directional) continue;
        const auto y = shBasis(sh.bands, -glm::normalize(l.vector));
        for (size_t k = 0; k < L.size(); ++k) {
            const uint32_t band = uint32_t(std::sqrt(double(k)));
            L[k] += 4 * std::numbers::pi * l.color * (y[k] * capBandFactor(band, std::cos(l.spread)));
        }
    }
    return L;
}

glm::dvec3 shTruth(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level, const glm::dvec3& p,
                   const ShModel& sh, bool global, const std::vector<Light>& lights, double ka, const glm::dvec3& La,
                   double stepDeltaRef) {
    const auto& info = volume.info();
    const double deltaRef = *std::min_element(info.spacing.begin(), info.spacing.end());
    const double reach = global ? std::numeric_limits<double>::infinity() : sh.radius * deltaRef;
    auto V = [&](const glm::dvec3& w) { return transmittanceToLight(volume, tf, level, p, w, stepDeltaRef, reach); };
    glm::dvec3 sum(0.0);
    if (sh.environment.empty()) {
        if (ka * La != glm::dvec3(0.0)) {
            const auto dirs = sphericalFibonacci(1024);
            for (const auto& w : dirs) sum += ka * La * V(w) / double(dirs.size());
        }
    } else {
        const uint32_t n = sh.envSubdivision;
        const double dTheta = std::numbers::pi / sh.envHeight / n, dPhi = 2 * std::numbers::pi / sh.envWidth / n;
        for (uint32_t j = 0; j < sh.envHeight * n; ++j)
            for (uint32_t i = 0; i < sh.envWidth * n; ++i) {
                const double theta = (j + 0.5) * dTheta, phi = (i + 0.5) * dPhi;
                const glm::dvec3 w(std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi));
                const glm::dvec3& E = sh.environment[(j / n) * sh.envWidth + i / n];
                if (E != glm::dvec3(0.0)) sum += E * V(w) * std::sin(theta) * dTheta * dPhi / (4 * std::numbers::pi);
            }
    }
    const glm::dvec3 x = IndexToWorld::of(volume.info()).world(p);
    // An area light: the mean of T over 64 directions spread evenly over its
    // cone (a spherical Fibonacci set on the cap), each to the light.
    auto overCone = [&](const glm::dvec3& axis, double c, const auto& along) {
        const glm::dvec3 u = glm::normalize(std::abs(axis.x) < 0.9 ? glm::cross(axis, glm::dvec3(1, 0, 0))
                                                                   : glm::cross(axis, glm::dvec3(0, 1, 0)));
        const glm::dvec3 v = glm::cross(axis, u);
        const int n = 64;
        const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
        double t = 0;
        for (int i = 0; i < n; ++i) {
            const double z = 1 - (1 - c) * (i + 0.5) / n, r = std::sqrt(std::max(0.0, 1 - z * z));
            t += along(z * axis + r * std::cos(golden * i) * u + r * std::sin(golden * i) * v);
        }
        return t / n;
    };
    for (const auto& l : lights) {
        if (l.directional) {
            const glm::dvec3 towards = -glm::normalize(l.vector);
            sum += l.color * (l.spread > 0 ? overCone(towards, std::cos(l.spread), V) : V(towards));
            continue;
        }
        const glm::dvec3 d = l.vector - x;
        const double dist = glm::length(d);
        if (l.spread > 0 && dist > l.spread) {
            // To the sphere's near surface along each direction of its cone.
            sum += l.color * overCone(d / dist, std::sqrt(1 - (l.spread / dist) * (l.spread / dist)), [&](const glm::dvec3& w) {
                       const double b = glm::dot(w, d), hit = b - std::sqrt(std::max(0.0, b * b - dist * dist + l.spread * l.spread));
                       return transmittanceToLight(volume, tf, level, p, w, stepDeltaRef, std::min(reach, hit));
                   });
            continue;
        }
        if (l.spread > 0) {  // inside the sphere: lit from every side, nothing between
            sum += l.color;
            continue;
        }
        if (dist < 1e-6) continue;  // a light at the point itself
        sum += l.color * transmittanceToLight(volume, tf, level, p, d / dist, stepDeltaRef, std::min(reach, dist));
    }
    return sum;
}

LightRay lightAlongRay(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level,
                       const glm::dvec3& p, const glm::dvec3& toLight, double stepDeltaRef, double maxLength) {
    const auto& info = volume.info();
    const double deltaRef = *std::min_element(info.spacing.begin(), info.spacing.end());
    const glm::dvec3 dq = glm::inverse(IndexToWorld::of(info).A) * toLight;
    LightRay r;
    double t0, t1;
    if (!clip(p, dq, info.dims, t0, t1)) return r;
    const double len = std::min(t1, maxLength), h = stepDeltaRef * deltaRef;  // p is inside: the ray starts at 0
    const uint64_t n = std::max<uint64_t>(1, uint64_t(std::ceil(len / h)));
    for (uint64_t k = 0; k < n; ++k) {
        const glm::dvec4 rgba = transfer(tf, volume.field(level, p + (double(k) + 0.5) * (len / n) * dq));
        const double a = 1 - std::exp(-(-std::log(1 - std::min(rgba.a, kAlphaMax)) / deltaRef * (len / n)));
        r.emission += r.transmittance * a * glm::dvec3(rgba);
        r.transmittance *= 1 - a;
    }
    return r;
}

double transmittanceToLight(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level,
                            const glm::dvec3& p, const glm::dvec3& toLight, double stepDeltaRef, double maxLength) {
    return lightAlongRay(volume, tf, level, p, toLight, stepDeltaRef, maxLength).transmittance;
}

double voxelJitter(int64_t x, int64_t y, int64_t z, uint32_t m) {
    return pixelJitter(uint32_t(x) + 7919u * uint32_t(z), uint32_t(y) + 104729u * m);
}

std::vector<double> ambientGrid(const DenseLevels& volume, const Scene& scene) {
    std::vector<ControlPoint> tf = scene.tf;
    const auto& lv = volume.info().levels[scene.level];
    const double s = std::ldexp(1.0, int(scene.level));
    std::vector<double> grid(lv.dims[0] * lv.dims[1] * lv.dims[2]);
    for (uint64_t z = 0; z < lv.dims[2]; ++z)
        for (uint64_t y = 0; y < lv.dims[1]; ++y)
            for (uint64_t x = 0; x < lv.dims[0]; ++x) {
                const glm::dvec3 p = s * glm::dvec3(x, y, z) + (s - 1) / 2;  // the voxel's centre in level-0 index units
                grid[x + lv.dims[0] * (y + lv.dims[1] * z)] = ambientOcclusion(
                    volume, tf, scene.level, p, scene.ao, voxelJitter(int64_t(x), int64_t(y), int64_t(z), scene.level));
            }
    return grid;
}

double pixelJitter(uint32_t x, uint32_t y) {
    uint32_t v = x * 1973u + y * 9277u + 26699u;
    v = v * 747796405u + 2891336453u;
    uint32_t w = ((v >> ((v >> 28u) + 4u)) ^ v) * 277803737u;
    w = (w >> 22u) ^ w;
    return double(w >> 8u) / 16777216.0;
}

namespace {

struct Ray {
    glm::dvec3 origin, dir;  // world; dir unit
};

// Camera: f the unit view direction, R and U right and up scaled to half the
// image plane, at distance 1 for perspective (half height tan(fov/2)), the
// world height for orthographic; R spans W/H times U.
struct Camera {
    glm::dvec3 eye, f, R, U;
    bool orthographic;
    uint32_t W, H;

    explicit Camera(const Scene& s) : eye(s.eye), orthographic(s.orthographic), W(s.width), H(s.height) {
        f = glm::normalize(s.target - s.eye);
        const glm::dvec3 right = glm::normalize(glm::cross(f, s.up));
        const glm::dvec3 up = glm::cross(right, f);
        const double halfH = orthographic ? s.orthoHeight / 2 : std::tan(s.vfovDegrees * std::numbers::pi / 360);
        U = up * halfH;
        R = right * (halfH * double(W) / double(H));
    }
    Ray ray(uint32_t i, uint32_t j) const {
        const double sx = 2 * (i + 0.5) / W - 1, sy = 1 - 2 * (j + 0.5) / H;
        if (orthographic) return {eye + sx * R + sy * U, f};
        return {eye, glm::normalize(f + sx * R + sy * U)};
    }
};

class Integrator {
public:
    Integrator(const DenseLevels& v, const Scene& s) : vol_(v), s_(s), map_(IndexToWorld::of(v.info())) {
        toIndex_ = glm::inverse(map_.A);
        normalMap_ = glm::transpose(toIndex_);
        deltaRef_ = *std::min_element(v.info().spacing.begin(), v.info().spacing.end());
        lights_ = s.lights;
        if (lights_.empty() && s.shading == Shading::BlinnPhong)
            lights_.push_back({true, glm::normalize(s.target - s.eye), {1, 1, 1}});
        for (auto& l : lights_)
            if (l.directional) l.vector = glm::normalize(l.vector);
        gradientStep_ = std::ldexp(1.0, int(s.gradientLevel == UINT32_MAX ? s.level : s.gradientLevel));
        if (s.shading == Shading::BlinnPhong && s.voxelGradient) {
            // The central differences of gradientLights at every voxel
            // centre of the level, per index axis; shading interpolates them.
            const auto& lv = v.info().levels[s.level].dims;
            const double m = std::ldexp(1.0, int(s.level));
            for (auto& g : voxelGradient_) g.resize(lv[0] * lv[1] * lv[2]);
            for (uint64_t z = 0; z < lv[2]; ++z)
                for (uint64_t y = 0; y < lv[1]; ++y)
                    for (uint64_t x = 0; x < lv[0]; ++x) {
                        const glm::dvec3 g = centralDifferences(m * glm::dvec3(x, y, z) + (m - 1) / 2);
                        for (int a = 0; a < 3; ++a) voxelGradient_[a][x + lv[0] * (y + lv[1] * z)] = g[a];
                    }
        }
        if (s.shading == Shading::AmbientOcclusion && s.ao.spacing == 1) ambient_ = ambientGrid(v, s);
        if (s.shading == Shading::AmbientOcclusion && s.ao.spacing > 1) {
            const double m = std::ldexp(1.0, int(s.level));
            forLatticePoints(s.ao.spacing, aoDims_, [&](const glm::dvec3& at, size_t) {
                const glm::dvec3 p = m * at + (m - 1) / 2;
                aoLattice_.push_back(ambientOcclusion(v, s.tf, s.level, p, s.ao,
                                                      voxelJitter(int64_t(at.x), int64_t(at.y), int64_t(at.z), s.level)));
            });
        }
        if (s.shading == Shading::ShVisibility) {
            forLatticePoints(s.sh.spacing, shDims_, [&](const glm::dvec3& at, size_t i) {
                const auto c = shTexelCoefficients(v, s.tf, s.level, s.level, at, s.sh);
                if (shGrid_.empty()) shGrid_.assign(c.size(), std::vector<double>(shDims_[0] * shDims_[1] * shDims_[2]));
                for (size_t k = 0; k < c.size(); ++k) shGrid_[k][i] = c[k];
            });
            shLight_ = shLight(s.sh, lights_, s.ka, s.ambient);
        }
        if (s.shading == Shading::Shadowed) {
            // T to the one light on the level's voxels (to the volume's exit
            // or to a point light's position), shading interpolates it like pwi's cache.
            const auto& lv = v.info().levels[s.level].dims;
            const double m = std::ldexp(1.0, int(s.level));
            const Light& light = lights_.at(0);
            ambient_.resize(lv[0] * lv[1] * lv[2]);
            for (auto& c : scattered_) c.resize(ambient_.size());
            for (uint64_t z = 0; z < lv[2]; ++z)
                for (uint64_t y = 0; y < lv[1]; ++y)
                    for (uint64_t x = 0; x < lv[0]; ++x) {
                        const glm::dvec3 p = m * glm::dvec3(x, y, z) + (m - 1) / 2;
                        LightRay r;
                        if (light.directional) {
                            r = lightAlongRay(v, s.tf, s.level, p, -light.vector, s.shadowStep);
                        } else {
                            const glm::dvec3 d = light.vector - map_.world(p);
                            const double dist = glm::length(d);
                            if (dist > 1e-6) r = lightAlongRay(v, s.tf, s.level, p, d / dist, s.shadowStep, dist);
                        }
                        ambient_[x + lv[0] * (y + lv[1] * z)] = r.transmittance;
                        for (int c = 0; c < 3; ++c) scattered_[c][x + lv[0] * (y + lv[1] * z)] = r.emission[c];
                    }
        }
    }

    glm::dvec4 pixel(const Ray& ray, double jitter) const {
        const glm::dvec3 q0 = toIndex_ * (ray.origin - map_.origin), dq = toIndex_ * ray.dir;
        double tNear, tFar;
        if (!clip(q0, dq, vol_.info().dims, tNear, tFar)) return glm::dvec4(0);
        const double len = tFar - tNear;
        double T = 1;
        glm::dvec3 C(0);
        auto add = [&](double t, double dt) {
            const glm::dvec3 q = q0 + t * dq;
            const glm::dvec4 rgba = transfer(s_.tf, vol_.field(s_.level, q));
            if (rgba.a <= 0) return;
            const double sigma = -std::log(1 - std::min(rgba.a, kAlphaMax)) / deltaRef_;
            const double a = 1 - std::exp(-sigma * dt);
            C += T * a * shade(glm::dvec3(rgba), q, ray.origin + t * ray.dir, -ray.dir);
            T *= 1 - a;
        };
        if (s_.integration == Integration::Converged) {
            const uint64_t n = std::max<uint64_t>(1, uint64_t(std::ceil(len / deltaRef_ * s_.substepsPerDeltaRef)));
            const double h = len / double(n);
            for (uint64_t k = 0; k < n; ++k) add(tNear + (double(k) + 0.5) * h, h);
        } else {
            // Segments of dt from the entry, the last one shorter, each
            // sampled once at its jittered offset.
            const double dt = s_.stepDeltaRef * deltaRef_;
            const uint64_t segments = uint64_t(std::ceil(len / dt));
            for (uint64_t k = 0; k < segments; ++k) {
                const double s0 = double(k) * dt, seg = std::min(dt, len - s0);
                if (seg > 0) add(tNear + s0 + jitter * seg, seg);
            }
        }
        return {C, 1 - T};
    }

private:
    double opacity(const glm::dvec3& q) const { return transfer(s_.tf, vol_.field(s_.level, q)).a; }

    // A cache's texel lattice of spacing sp on the scene's level: index j =
    // 0, 1, 2, ... per axis at level voxel clamp(sp (j - 1) + (sp - 1)/2, 0,
    // d - 1), so that every texel of the cache, the aprons' included, is one
    // of its points. Sets dims and calls f(position, linear index) for each
    // point, x fastest.
    template <class F> void forLatticePoints(uint32_t sp, uint64_t (&dims)[3], F f) const {
        const auto& lv = vol_.info().levels[s_.level].dims;
        for (int a = 0; a < 3; ++a) dims[a] = (lv[a] + sp - 1) / sp + 2;
        size_t i = 0;
        for (uint64_t z = 0; z < dims[2]; ++z)
            for (uint64_t y = 0; y < dims[1]; ++y)
                for (uint64_t x = 0; x < dims[0]; ++x, ++i) {
                    const glm::dvec3 j(x, y, z);
                    glm::dvec3 at;
                    for (int a = 0; a < 3; ++a)
                        at[a] = std::clamp(double(sp) * (j[a] - 1) + (sp - 1) / 2.0, 0.0, double(lv[a]) - 1);
                    f(at, i);
                }
    }

    // Trilinear on that lattice at j = (x - (sp - 1)/2) / sp + 1, x the level
    // position of q clamped to the level's voxel centres: f(index, weight)
    // for each of the 8 corners with a weight.
    template <class F> void forLatticeCorners(const glm::dvec3& q, uint32_t spacing, const uint64_t (&dims)[3], F f) const {
        const auto& lv = vol_.info().levels[s_.level].dims;
        const double m = std::ldexp(1.0, int(s_.level)), sp = spacing;
        glm::dvec3 jf;
        for (int a = 0; a < 3; ++a) {
            const double p0 = std::clamp(q[a], 0.0, double(vol_.info().dims[a]) - 1);
            const double x = std::clamp((p0 - (m - 1) / 2) / m, 0.0, double(lv[a]) - 1);
            jf[a] = (x - (sp - 1) / 2) / sp + 1;
        }
        const glm::dvec3 fl = glm::floor(jf), t = jf - fl;
        for (int c = 0; c < 8; ++c) {
            const int d[3] = {c & 1, (c >> 1) & 1, c >> 2};
            double w = 1;
            size_t idx = 0, stride = 1;
            for (int a = 0; a < 3; ++a) {
                w *= d[a] ? t[a] : 1 - t[a];
                idx += size_t(std::min<int64_t>(int64_t(fl[a]) + d[a], int64_t(dims[a]) - 1)) * stride;
                stride *= dims[a];
            }
            if (w != 0) f(idx, w);
        }
    }

    glm::dvec3 shade(const glm::dvec3& colour, const glm::dvec3& q, const glm::dvec3& x, const glm::dvec3& toEye) const {
        if (s_.shading == Shading::Emission) return colour;
        if (s_.shading == Shading::AmbientOcclusion) {
            double A = 0;
            if (s_.ao.spacing == 1)
                A = interpolate(ambient_, vol_.info().levels[s_.level].dims, vol_.info().dims, s_.level, q);
            else
                forLatticeCorners(q, s_.ao.spacing, aoDims_, [&](size_t i, double w) { A += w * aoLattice_[i]; });
            return colour * (s_.ambient * A + gradientLights(q, x, toEye));
        }
        if (s_.shading == Shading::ShVisibility) {
            std::vector<double> v(shGrid_.size(), 0.0);
            forLatticeCorners(q, s_.sh.spacing, shDims_, [&](size_t i, double w) {
                for (size_t k = 0; k < v.size(); ++k) v[k] += w * shGrid_[k][i];
            });
            glm::dvec3 radiance(0.0);
            for (size_t k = 0; k < v.size(); ++k) radiance += v[k] * shLight_[k] / (4 * std::numbers::pi);
            for (const auto& l : lights_) {
                if (l.directional) continue;
                const glm::dvec3 d = l.vector - x;
                const double dist = glm::length(d);
                if (dist < 1e-6 && l.spread == 0) continue;
                // A sphere light: the mean over the cone it subtends (all
                // directions from inside it).
                const double c = l.spread == 0 ? 1 : dist > l.spread ? std::sqrt(1 - (l.spread / dist) * (l.spread / dist)) : -1;
                const auto y = shBasis(s_.sh.bands, dist > 0 ? d / dist : glm::dvec3(0, 1, 0));
                double f[4];
                for (uint32_t band = 0; band < 4; ++band) f[band] = capBandFactor(band, c);
                double vis = 0;
                for (size_t k = 0; k < v.size(); ++k) vis += v[k] * y[k] * f[uint32_t(std::sqrt(double(k)))];
                radiance += l.color * std::clamp(vis, 0.0, 1.0);
            }
            return colour * glm::max(radiance, glm::dvec3(0.0));
        }
        if (s_.shading == Shading::SingleScattering) {
            // Shadow rays from q itself, to every light and over the environment.
            return colour * shTruth(vol_, s_.tf, s_.level, q, s_.sh, true, lights_, s_.ka, s_.ambient, s_.shadowStep);
        }
        if (s_.shading == Shading::Shadowed) {
            const auto& lv = vol_.info().levels[s_.level].dims;
            const double T = interpolate(ambient_, lv, vol_.info().dims, s_.level, q);
            glm::dvec3 S(0.0);
            if (s_.scatter > 0)
                for (int c = 0; c < 3; ++c) S[c] = interpolate(scattered_[c], lv, vol_.info().dims, s_.level, q);
            return colour * (s_.ambient * s_.ka + lights_.at(0).color * (T * henyeyGreenstein(x, toEye) + s_.scatter * S));
        }
        return colour * (s_.ambient * s_.ka + gradientLights(q, x, toEye));
    }

    // pwi's phase, normalised so that the isotropic one is 1, of the angle
    // between the direction the one light travels at x and the one towards the eye.
    double henyeyGreenstein(const glm::dvec3& x, const glm::dvec3& toEye) const {
        const double g = s_.phaseG;
        const Light& l = lights_.at(0);
        glm::dvec3 travel = l.vector;
        if (!l.directional) {
            const double dist = glm::length(x - l.vector);
            if (dist < 1e-6) return 1;
            travel = (x - l.vector) / dist;
        }
        const double k = 1 + g * g - 2 * g * glm::dot(travel, toEye);
        return (1 - g * g) / (k * std::sqrt(k));
    }

    // The opacity's index-space gradient at q by central differences over
    // 2^level level-0 voxels along each axis, taken at q clamped to the box
    // of the voxel centres, as the value is (docs/rendering.md, "phong").
    glm::dvec3 centralDifferences(const glm::dvec3& q) const {
        const auto& d = vol_.info().dims;
        const glm::dvec3 c = glm::clamp(q, glm::dvec3(0.0), glm::dvec3(double(d[0]) - 1, double(d[1]) - 1, double(d[2]) - 1));
        return opacityDifferences(vol_, s_.tf, s_.level, c, gradientStep_) / (2 * gradientStep_);
    }

    // Blinn-Phong's diffuse and specular terms summed over the lights (phong,
    // and lao's lights): zero where the opacity gradient is too small for a normal.
    glm::dvec3 gradientLights(const glm::dvec3& q, const glm::dvec3& x, const glm::dvec3& toEye) const {
        glm::dvec3 radiance(0.0);
        if (lights_.empty()) return radiance;
        // Central differences of the opacity along each index axis at q, or
        // interpolated from the voxels' (voxelGradient), then to world space through A^-T.
        glm::dvec3 gIndex;
        if (s_.voxelGradient) {
            for (int a = 0; a < 3; ++a)
                gIndex[a] = interpolate(voxelGradient_[a], vol_.info().levels[s_.level].dims, vol_.info().dims, s_.level, q);
        } else {
            gIndex = centralDifferences(q);
        }
        const glm::dvec3 g = normalMap_ * gIndex;
        const double gl = glm::length(g);
        if (!(gl * deltaRef_ > kMinGradient)) return radiance;
        const glm::dvec3 n = -g / gl;
        for (const auto& l : lights_) {
            glm::dvec3 wi;
            if (l.directional) {
                wi = -l.vector;
            } else {
                const glm::dvec3 d = l.vector - x;
                const double dist = glm::length(d);
                if (dist < 1e-6) continue;
                wi = d / dist;
            }
            const double diffuse = s_.kd * std::max(glm::dot(n, wi), 0.0);
            const glm::dvec3 half = wi + toEye;
            const double hl = glm::length(half);
            const double specular = hl > 1e-6 ? s_.ks * std::pow(std::max(glm::dot(n, half / hl), 0.0), s_.shininess) : 0;
            radiance += l.color * (diffuse + specular);
        }
        return radiance;
    }

    const DenseLevels& vol_;
    const Scene& s_;
    IndexToWorld map_;
    glm::dmat3 toIndex_, normalMap_;
    double deltaRef_ = 1, gradientStep_ = 1;
    std::vector<Light> lights_;
    std::vector<double> ambient_;  // A (lao) or T to the light (pwi) on the level's voxels
    std::array<std::vector<double>, 3> voxelGradient_;  // phong, voxelGradient: the index-space gradient on the level's voxels
    std::array<std::vector<double>, 3> scattered_;  // pwi: the shadow ray's emission S (R, G, B) on the level's voxels
    std::vector<std::vector<double>> shGrid_;  // sh: V_k on the texel lattice, one grid per k
    uint64_t shDims_[3] = {0, 0, 0};
    std::vector<double> aoLattice_;  // lao with --ao-spacing above 1: A on the texel lattice
    uint64_t aoDims_[3] = {0, 0, 0};
    std::vector<glm::dvec3> shLight_;          // sh: L_k
};

}  // namespace

std::vector<double> render(const DenseLevels& volume, const Scene& scene) {
    const Camera cam(scene);
    const Integrator integrator(volume, scene);
    std::vector<double> out(size_t(scene.width) * scene.height * 4);
    for (uint32_t j = 0; j < scene.height; ++j)
        for (uint32_t i = 0; i < scene.width; ++i) {
            const glm::dvec4 c = integrator.pixel(cam.ray(i, j), pixelJitter(i, j));
            for (int k = 0; k < 4; ++k) out[(size_t(j) * scene.width + i) * 4 + k] = c[k];
        }
    return out;
}

double ChannelErrors::worstRelativeRmse() const {
    return *std::max_element(relativeRmse.begin(), relativeRmse.end());
}

std::string ChannelErrors::describe() const {
    char buf[200];
    std::snprintf(buf, sizeof buf, "R %.3g G %.3g B %.3g A %.3g (colour %.3g; max abs R %.3g G %.3g B %.3g A %.3g)",
                  relativeRmse[0], relativeRmse[1], relativeRmse[2], relativeRmse[3], colourRelativeRmse, maxAbs[0],
                  maxAbs[1], maxAbs[2], maxAbs[3]);
    return buf;
}

ChannelErrors compare(const std::vector<float>& actual, const std::vector<double>& reference) {
    ChannelErrors e;
    std::array<double, 4> num{}, den{};
    for (size_t i = 0; i < actual.size() && i < reference.size(); ++i) {
        const int c = int(i % 4);
        if (!std::isfinite(actual[i])) e.finite = false;
        const double d = double(actual[i]) - reference[i];
        num[c] += d * d;
        den[c] += reference[i] * reference[i];
        e.maxAbs[c] = std::max(e.maxAbs[c], std::abs(d));
    }
    if (actual.size() != reference.size()) e.finite = false;
    for (int c = 0; c < 4; ++c) e.relativeRmse[c] = den[c] > 0 ? std::sqrt(num[c] / den[c]) : std::sqrt(num[c]);
    const double n = num[0] + num[1] + num[2], d = den[0] + den[1] + den[2];
    e.colourRelativeRmse = d > 0 ? std::sqrt(n / d) : std::sqrt(n);
    return e;
}

}  // namespace svi::reference
