// The brute-force reference of the optical model, written from
// docs/rendering.md and sharing no code with render/ or illumination/: its
// own camera and ray set-up, index-to-world map, box clipping, sampling rule,
// transfer-function evaluation (the control points themselves, not the
// 4096-entry table), shading formulas and compositing, all in double
// precision. The only inputs it takes from the code under test are data: the
// store's voxels and geometry fields, the transfer function's control points
// and the frame's camera, light and material values.
//
// Two integrators:
//   Converged - the integral L = ∫ T σt s dx itself, by the midpoint rule
//               on substeps of Δref / substepsPerDeltaRef (default 64:
//               within ~1.4e-4 relative of the limit in colour and 1e-6 in
//               alpha on a lit phantom; ModelReference.SubstepsConverge). Distance to it is the
//               renderer's whole error: discretisation, the table, 32-bit
//               floats, quantisation, early termination.
//   Segments  - the renderer's documented discretisation (segments of
//               step·Δref, the last one shorter, one sample at a per-pixel
//               jittered offset in each): distance to it isolates
//               implementation error from discretisation error.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>
#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

#include "sparse/store.h"

namespace svi::illumination {
struct TechniqueParams;
}
namespace svi::render {
class TransferFunction;
struct FrameSettings;
}  // namespace svi::render

namespace svi::reference {

/// Every level of a store as dense arrays of doubles, decoded here from the
/// native voxel bytes (no float on the way in).
class DenseLevels {
public:
    explicit DenseLevels(const sparse::Store& store);
    const sparse::StoreInfo& info() const { return info_; }
    /// Voxel of level m, coordinates clamped to the level.
    double at(uint32_t m, int64_t x, int64_t y, int64_t z) const;
    /// The field of level m at level-0 index position p (docs/rendering.md,
    /// "Sampling"): p clamped to the level-0 voxel centres, mapped to level m
    /// as (p − (2^m − 1)/2) / 2^m, trilinear there, clamped to the level's
    /// voxel centres.
    double field(uint32_t m, const glm::dvec3& p) const;

private:
    sparse::StoreInfo info_;
    std::vector<std::vector<double>> voxels_;  // per level, x fastest
};

/// World position of level-0 index position p: origin + A p, A's columns the
/// store's unit index axes scaled by the spacing (docs/store-format.md).
struct IndexToWorld {
    glm::dmat3 A{1.0};
    glm::dvec3 origin{0.0};
    static IndexToWorld of(const sparse::StoreInfo& info);
    glm::dvec3 world(const glm::dvec3& p) const { return origin + A * p; }
};

struct ControlPoint {
    double value;
    glm::dvec4 rgba;
};

struct Light {
    bool directional = true;
    glm::dvec3 vector{0, -1, 0};  // direction light travels / world position
    glm::dvec3 color{1, 1, 1};
    /// ShVisibility's area lights (docs/rendering.md, "sh"): directional, the
    /// half-angle of the cone it arrives from; point, the radius of the
    /// sphere it is; its intensity spread evenly over the directions it subtends.
    double spread = 0;
};

/// The mean over the cap of directions within angle acos(c) of a direction d
/// of the band-l part of Y_k, relative to Y_k(d): ∫_c^1 P_l(t) dt / (1 − c),
/// here by Simpson's rule on the Legendre recurrence.
double capBandFactor(uint32_t l, double c);

/// AmbientOcclusion: lao's model, s = c (La A + the BlinnPhong lights'
/// diffuse and specular terms), A interpolated from ambientGrid; no default light.
/// Shadowed: pwi's model, s = c (La ka + Ll (T_l p + W S)), T_l and S
/// marched from the level's voxel centres (to the box's exit, or to a point
/// light; lightAlongRay) and interpolated like pwi's cache, p the
/// Henyey-Greenstein phase of phaseG normalised so that the isotropic one is 1.
/// SingleScattering: the limit the path tracer reaches with one scattering
/// event and the isotropic phase, s = c (1/4π) ∫ T(w) L_in(w) dw with T
/// marched from the sample point itself to the volume box's exit (shTruth,
/// global, on steps of shadowStep Δref): every directional and point light
/// (each Ll T towards it; an area light, T averaged over 64 directions spread
/// evenly over its cone), and the environment: the model's map (sh's
/// fields), or else the uniform ka La.
/// ShVisibility: sh's model, s = c (1/4π) Σ_k V_k L_k with V_k the local
/// visibility's coefficients on the texel lattice of the model's spacing
/// (shTexelCoefficients), interpolated trilinearly like the cache, and L_k
/// the light's (shLight), plus Ll clamp(Σ_k V_k Y_k(w_p), 0, 1) per point light.
enum class Shading { Emission, BlinnPhong, AmbientOcclusion, Shadowed, SingleScattering, ShVisibility };

/// Local ambient occlusion (docs/rendering.md, "lao"), lengths in units of Δref.
struct AoModel {
    double radius = 4, offset = 0.5, step = 1;
    uint32_t directions = 16;
    bool dirac = false;
    uint32_t spacing = 1;  // A on the texel lattice of that spacing (--ao-spacing), interpolated between its points
    /// The far zone (--ao-far, 0: none): from `far` Δref on, the rays sample
    /// level farLevel in steps 2^farLevel times longer.
    double far = 0;
    uint32_t farLevel = 1;
};

/// N unit directions by the spherical Fibonacci rule of docs/rendering.md.
std::vector<glm::dvec3> sphericalFibonacci(uint32_t n);

/// A at level-0 index position p (eq. 11 with g_A = 1/(R − a), or the Dirac
/// form), sampling the opacity of level `level`; the medium is empty outside
/// the volume box. Each direction's ray is cut into segments of `step`, the
/// last one shorter, with the opacity at offset j of each segment; with a
/// far zone, [a, far] so and [far, R] in segments of 2^farLevel steps through
/// level farLevel.
double ambientOcclusion(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level,
                        const glm::dvec3& p, const AoModel& ao, double j = 0.5);

/// The transmittance from level-0 index position p to the volume box's exit
/// (or over `maxLength` world units, if sooner) along the unit world
/// direction `toLight`, marched through level `level` by the midpoint rule
/// on steps of `stepDeltaRef` Δref (the exact answer pwi approximates;
/// Shading::Shadowed uses it with Δref/8).
double transmittanceToLight(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level,
                            const glm::dvec3& p, const glm::dvec3& toLight, double stepDeltaRef,
                            double maxLength = std::numeric_limits<double>::infinity());
/// That ray's transmittance and the light its medium emits towards p,
/// emission-absorption composited front to back on the same midpoints:
/// S = Σ_k T_k (1 − e^(−σt,k h)) c_k (pwi's in-scattering treated as emission).
struct LightRay {
    double transmittance = 1;
    glm::dvec3 emission{0.0};
};
LightRay lightAlongRay(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level,
                       const glm::dvec3& p, const glm::dvec3& toLight, double stepDeltaRef,
                       double maxLength = std::numeric_limits<double>::infinity());

/// The segment offset j of voxel (x, y, z) of level m (docs/rendering.md, "lao").
double voxelJitter(int64_t x, int64_t y, int64_t z, uint32_t m);
/// Spherical-harmonic visibility (docs/rendering.md, "sh"), lengths in Δref.
struct ShModel {
    uint32_t bands = 3;
    double radius = 8, step = 1;
    uint32_t directions = 64;
    uint32_t spacing = 1;  // the cache's texel spacing in voxels of the level
    /// A lat-long map (docs/rendering.md: row 0 at the top, +y up), or none:
    /// the uniform ambient ka La.
    uint32_t envWidth = 0, envHeight = 0;
    std::vector<glm::dvec3> environment;
    /// shTruth's quadrature of the map: each texel cut into n x n cells of
    /// equal steps in polar angle and azimuth, each weighted by its own
    /// sin θ Δθ Δφ (n = 1: the texel centres).
    uint32_t envSubdivision = 1;
};

/// Y_k(w) for k < bands² (k = l(l + 1) + m), built from std::assoc_legendre
/// with the polar axis z: K_l^m P_l^|m|(cos θ) times √2 cos(mφ) (m > 0),
/// √2 sin(|m|φ) (m < 0) or 1, without the Condon-Shortley phase.
std::vector<double> shBasis(uint32_t bands, const glm::dvec3& w);
/// The transmittances T(p, p + R w_i) over the model's N spherical Fibonacci
/// directions, each ray cut into segments of the step from 0 (the last one
/// shorter) with the opacity at offset j of each (lao's Dirac form, a = 0).
std::vector<double> localTransmittances(const DenseLevels& volume, const std::vector<ControlPoint>& tf,
                                        uint32_t level, const glm::dvec3& p, const ShModel& sh, double j);
/// The same with ray i starting at starts[i].
std::vector<double> localTransmittances(const DenseLevels& volume, const std::vector<ControlPoint>& tf,
                                        uint32_t level, const std::vector<glm::dvec3>& starts, const ShModel& sh, double j);
/// The coefficients of the cache texel at level voxel position v (level
/// coordinates) of `level`, sampling the field of `fieldLevel`: at spacing
/// 1 the rays start at v; at spacing s > 1 ray i starts at
/// clamp(v + s (h_i − 1/2), 0, d − 1) with h_i three hashes of the texel and
/// i (docs/rendering.md, "sh"). Offset j: the voxel jitter of floor(v).
std::vector<double> shTexelCoefficients(const DenseLevels& volume, const std::vector<ControlPoint>& tf,
                                        uint32_t level, uint32_t fieldLevel, const glm::dvec3& v, const ShModel& sh);
/// V_k = (4π/N) Σ_i T_i Y_k(w_i) of those transmittances.
std::vector<double> shProject(const ShModel& sh, const std::vector<double>& transmittances);
/// L_k per channel: the environment's ∫ E Y_k dω over the map's texels (each
/// its solid angle) or ka La √(4π) δ_k0, plus 4π Ll Y_k(−light direction)
/// for every directional light.
std::vector<glm::dvec3> shLight(const ShModel& sh, const std::vector<Light>& lights, double ka, const glm::dvec3& La);
/// The exact in-scattered light at p, (1/4π) ∫ V(w) L_in(w) dw, with V the
/// true transmittance over R (local) or to the volume box's exit (global),
/// marched by the midpoint rule on steps of `stepDeltaRef` Δref along each of the
/// quadrature directions: the map's texels (envSubdivision² points each,
/// weights their solid angles) or, for the uniform ambient, 1024 spherical
/// Fibonacci directions (none where ka La is 0); directional lights add
/// Ll V(−direction), point lights Ll V towards them over their distance.
glm::dvec3 shTruth(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level, const glm::dvec3& p,
                   const ShModel& sh, bool global, const std::vector<Light>& lights, double ka, const glm::dvec3& La,
                   double stepDeltaRef = 0.125);

enum class Integration { Converged, Segments };

/// A transfer function's control points, as given (data, not the table).
std::vector<ControlPoint> controlPoints(const render::TransferFunction& tf);
/// sh's parameters as the model's (the environment's texels copied).
/// sh's parameters as the model's, with the environment's texels copied.
ShModel shModelOf(const illumination::TechniqueParams& p);

/// One frame, as plain values.
struct Scene {
    // camera (docs/rendering.md, "Camera")
    bool orthographic = false;
    glm::dvec3 eye{0, 0, 1}, target{0, 0, 0}, up{0, 1, 0};
    double vfovDegrees = 30, orthoHeight = 1;
    uint32_t width = 64, height = 64;
    // model
    std::vector<ControlPoint> tf;
    Shading shading = Shading::Emission;
    std::vector<Light> lights;        // BlinnPhong: empty -> one headlight along the view
    double ka = 0.25, kd = 0.75, ks = 0.35, shininess = 32;
    bool voxelGradient = false;       // BlinnPhong: the gradient at the level's voxels, interpolated
    glm::dvec3 ambient{1, 1, 1};
    double phaseG = 0;                // Shadowed: Henyey-Greenstein g
    double scatter = 0;               // Shadowed: the in-scattering's weight W
    AoModel ao;                       // AmbientOcclusion
    ShModel sh;                       // ShVisibility
    double shadowStep = 0.125;        // Shadowed: Δref of the brute-force shadow rays
    uint32_t level = 0;               // store level sampled
    // BlinnPhong: h = 2^gradientLevel level-0 voxels, the pool's level where
    // a level-of-detail cut samples coarser bricks (UINT32_MAX: `level`).
    uint32_t gradientLevel = UINT32_MAX;
    // discretisation
    Integration integration = Integration::Converged;
    double stepDeltaRef = 0.5;        // Segments: step in units of Δref
    uint32_t substepsPerDeltaRef = 64;  // Converged
};

/// The central differences of the opacity at level-0 index position p over
/// h level-0 voxels, α(p + h e_a) − α(p − h e_a) per index axis a, sampling
/// the field of `level` (tf sorted by value): BlinnPhong's gradient is
/// these / 2h; with voxelGradient, these at the level's voxel centres,
/// interpolated.
glm::dvec3 opacityDifferences(const DenseLevels& volume, const std::vector<ControlPoint>& tf, uint32_t level,
                              const glm::dvec3& p, double h);

/// A on every voxel of `level` (x fastest), the cache the AmbientOcclusion
/// shading interpolates.
std::vector<double> ambientGrid(const DenseLevels& volume, const Scene& scene);

/// The scene a frame of the renderer describes, read from its data members.
Scene sceneOf(const render::TransferFunction& tf, const render::FrameSettings& fs, uint32_t level,
              Integration integration);

/// Premultiplied RGBA per pixel (alpha = 1 − T), row 0 at the top.
std::vector<double> render(const DenseLevels& volume, const Scene& scene);

/// The jittered offset j ∈ [0,1) of pixel (x, y), the hash documented in
/// docs/rendering.md ("Optical model").
double pixelJitter(uint32_t x, uint32_t y);

/// Distance of an image to the reference, per channel and pooled.
struct ChannelErrors {
    std::array<double, 4> relativeRmse{};  // R, G, B, A: sqrt(Σ(a−r)²) / sqrt(Σ r²)
    std::array<double, 4> maxAbs{};
    double colourRelativeRmse = 0;  // R, G and B pooled, alpha apart
    bool finite = true;
    double worstRelativeRmse() const;
    std::string describe() const;  // "R 1.2e-5 G ... A ..."
};
ChannelErrors compare(const std::vector<float>& actual, const std::vector<double>& reference);

}  // namespace svi::reference
