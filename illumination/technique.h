// The illumination technique interface. One technique per file in this
// folder, one registration line in registry.cpp; the GPU side of each is
// shaders/techniques/<name>.glsl, whose shade() the ray-cast template calls
// for every sample with non-zero opacity.
//
// Each technique carries its CPU reference shading in double precision, used
// by the reference renderer of the tests: the GPU image of a technique is
// checked against it, never against another GPU image.
#pragma once

#include <glm/vec3.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "illumination/light.h"

namespace svi::illumination {

/// What a shading call sees of one sample.
struct ShadingPoint {
    glm::dvec3 color;     // transfer-function colour c(f)
    glm::dvec3 position;  // world
    glm::dvec3 toEye;     // unit, towards the viewer (omega_o)
    glm::dvec3 gradient;  // world gradient of alpha(f(x)); only when needsGradient()
    double deltaRef = 1;  // smallest level-0 voxel spacing
};

struct ShadingContext {
    const std::vector<Light>* lights = nullptr;
    Material material;
    glm::dvec3 ambient{1, 1, 1};  // L_a
};

/// Which changes make a technique's caches stale (the later techniques keep
/// illumination volumes; ea and phong keep none).
enum Invalidation : unsigned { kNone = 0, kOnTransferFunction = 1, kOnLights = 2, kOnCamera = 4 };

class Technique {
public:
    virtual ~Technique() = default;
    virtual std::string_view name() const = 0;
    virtual std::string_view description() const = 0;
    /// The embedded SPIR-V module of the ray caster with this technique.
    std::string shaderName() const { return "raycast_" + std::string(name()); }
    virtual bool needsGradient() const = 0;
    virtual bool usesLights() const = 0;
    virtual unsigned invalidatedBy() const { return kNone; }
    /// Bytes of illumination caches the technique keeps.
    virtual uint64_t memory() const { return 0; }
    /// The radiance a sample sends towards the eye per unit extinction
    /// (replaces c in L = integral T sigma_t c dx), double precision.
    virtual glm::dvec3 shadeReference(const ShadingPoint&, const ShadingContext&) const = 0;
};

/// All techniques, in registry order.
const std::vector<const Technique*>& techniques();
/// The technique called `name`; throws InputError listing the valid names.
const Technique& findTechnique(std::string_view name, const std::string& field = "--technique");
std::string techniqueNames();  // "ea, phong"

// Registration: one function per technique file.
const Technique& eaTechnique();
const Technique& phongTechnique();

}  // namespace svi::illumination
