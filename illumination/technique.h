// The illumination technique interface. One technique per file in this
// folder, one registration line in registry.cpp; the GPU side of each is
// shaders/techniques/<name>.glsl, whose shade() the ray-cast template calls
// for every sample with non-zero opacity.
//
// A technique's accuracy is checked against the brute-force reference of
// tests/reference/, which is written from docs/rendering.md and shares no
// code with this folder: a formula wrong here cannot cancel there.
#pragma once

#include <glm/vec3.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "illumination/light.h"

namespace svi::illumination {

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
