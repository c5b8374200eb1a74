// phong: gradient-based Blinn-Phong (Levoy 1988; survey eq. 7-10).
//
//   s(x) = c(x) * ( La ka + sum_l Ll ( kd max(n.wi, 0) + ks max(n.h, 0)^shininess ) )
//
// n = -grad alpha(f(x)) / |grad alpha(f(x))| (the gradient of the opacity the
// transfer function assigns, by central differences of 2^level level-0 voxels;
// it points from opaque to clear); wi towards the light (directional: minus
// the direction light travels; point: towards its position); h the normalised
// half vector of wi and wo. Where |grad alpha| * delta_ref <= 1e-4 there is no
// normal and only the ambient term remains. No shadows: local illumination.
//
// Parameters: --light (any number; default one headlight), --material ka,kd,ks,shininess.
// GPU side: shaders/techniques/phong.glsl (same constants).
#include "illumination/technique.h"

namespace svi::illumination {

namespace {
class BlinnPhong final : public Technique {
public:
    std::string_view name() const override { return "phong"; }
    std::string_view description() const override {
        return "gradient-based Blinn-Phong (Levoy 1988): ambient + diffuse + specular, directional and point lights";
    }
    bool usesLights() const override { return true; }
};
}  // namespace

const Technique& phongTechnique() {
    static const BlinnPhong t;
    return t;
}

}  // namespace svi::illumination
