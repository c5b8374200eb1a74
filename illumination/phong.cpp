// phong: gradient-based Blinn-Phong (Levoy 1988; survey eq. 7-10).
//
//   s(x) = c(x) * ( La ka + sum_l Ll ( kd max(n.wi, 0) + ks max(n.h, 0)^shininess ) )
//
// n = -grad alpha(f(x)) / |grad alpha(f(x))| (the gradient of the opacity the
// transfer function assigns, by central differences of one level-0 voxel;
// it points from opaque to clear); wi towards the light (directional: minus
// the direction light travels; point: towards its position); h the normalised
// half vector of wi and wo. Where |grad alpha| * delta_ref <= 1e-4 there is no
// normal and only the ambient term remains. No shadows: local illumination.
//
// Parameters: --light (any number; default one headlight), --material ka,kd,ks,shininess.
// GPU side: shaders/techniques/phong.glsl (same constants).
#include <glm/geometric.hpp>
#include <cmath>

#include "illumination/technique.h"

namespace svi::illumination {

namespace {
constexpr double kMinGradient = 1e-4;

class BlinnPhong final : public Technique {
public:
    std::string_view name() const override { return "phong"; }
    std::string_view description() const override {
        return "gradient-based Blinn-Phong (Levoy 1988): ambient + diffuse + specular, directional and point lights";
    }
    bool needsGradient() const override { return true; }
    bool usesLights() const override { return true; }

    glm::dvec3 shadeReference(const ShadingPoint& p, const ShadingContext& ctx) const override {
        const Material& m = ctx.material;
        glm::dvec3 radiance = ctx.ambient * m.ka;
        double gl = glm::length(p.gradient);
        if (gl * p.deltaRef > kMinGradient && ctx.lights) {
            glm::dvec3 n = -p.gradient / gl;
            for (const Light& l : *ctx.lights) {
                glm::dvec3 wi;
                if (l.kind == Light::Kind::Directional) {
                    wi = -l.vector;
                } else {
                    glm::dvec3 toLight = l.vector - p.position;
                    double dist = glm::length(toLight);
                    if (dist < 1e-6) continue;
                    wi = toLight / dist;
                }
                double diffuse = m.kd * std::max(glm::dot(n, wi), 0.0);
                glm::dvec3 h = wi + p.toEye;
                double hl = glm::length(h);
                double specular = hl > 1e-6 ? m.ks * std::pow(std::max(glm::dot(n, h / hl), 0.0), m.shininess) : 0.0;
                radiance += l.color * (diffuse + specular);
            }
        }
        return p.color * radiance;
    }
};
}  // namespace

const Technique& phongTechnique() {
    static const BlinnPhong t;
    return t;
}

}  // namespace svi::illumination
