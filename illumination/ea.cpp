// ea: emission-absorption (Max 1995), the optical model of docs/rendering.md
// with nothing lit: a sample emits its transfer-function colour.
// Parameters: none. GPU side: shaders/techniques/ea.glsl.
#include "illumination/technique.h"

namespace svi::illumination {

namespace {
class EmissionAbsorption final : public Technique {
public:
    std::string_view name() const override { return "ea"; }
    std::string_view description() const override { return "emission-absorption (Max 1995), unlit"; }
    bool usesLights() const override { return false; }
};
}  // namespace

const Technique& eaTechnique() {
    static const EmissionAbsorption t;
    return t;
}

}  // namespace svi::illumination
