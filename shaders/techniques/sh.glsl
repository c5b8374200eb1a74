// sh: spherical-harmonic visibility (Kronander et al. 2012; survey section
// 4.5). The in-scattered light with an isotropic phase is
//   s = c * (1 / 4 pi) * integral V(w) L_in(w) dw  ~  c * (1 / 4 pi) sum_k V_k L_k
// with V_k the visibility's coefficients, read from the technique's cache
// (illumination/sh.cpp; the local or the global one, bound as
// layers 9, 10, 11, 12) at the sample's cell, and L_k the environment's and
// the directional lights' coefficients, projected on the host every frame:
// a light change costs no visibility update. A point light's direction
// changes along the ray, so its term Ll V(w_p) evaluates the visibility's
// expansion at the sample's direction to it; a sphere light's, the mean of
// that expansion over the cone the sphere subtends. Reference: tests/reference/.
#include "sh_common.glsl"

layout(binding = 9) uniform sampler3D shLayer0;
layout(binding = 10) uniform sampler3D shLayer1;
layout(binding = 11) uniform sampler3D shLayer2;
layout(binding = 12) uniform sampler3D shLayer3;
layout(std140, binding = 14) uniform ShLightBlock { ShLightParams shLight; };
// Up to 16 coefficients from four layers: shading only the samples that
// show is 8 % faster on lavapipe (lao's and pwi's one cache fetch is not).
#define SVI_SHADE_SHOWN_ONLY true

vec3 shade(vec3 color, vec3 xWorld, vec3 pIndex, vec3 toEye, SlotCell cell) {
    Sh16 v = shCoefficients(shLight.cache, shLayer0, shLayer1, shLayer2, shLayer3, shCell(shLight.cache, cell));
    vec3 radiance = vec3(shDot(v, Sh16(shLight.red[0], shLight.red[1], shLight.red[2], shLight.red[3])),
                         shDot(v, Sh16(shLight.green[0], shLight.green[1], shLight.green[2], shLight.green[3])),
                         shDot(v, Sh16(shLight.blue[0], shLight.blue[1], shLight.blue[2], shLight.blue[3])));
    loopCharge += frame.image.w;  // raycast.glsl, RayStateBlock
    for (uint i = 0u; i < frame.image.w; ++i) {
        if (lights[i].position.w == 0.0) continue;  // directional (and cones): in shLight
        vec3 toLight = lights[i].position.xyz - xWorld;
        float dist = length(toLight);
        float r = lights[i].color.w;  // a sphere light's radius (0: a point)
        if (dist < 1e-6 && r == 0.0) continue;
        Sh16 y = shBasis(toLight / max(dist, 1e-30));
        if (r > 0.0) {
            // The sphere subtends the cone cos(theta) = c from x (inside
            // it, every direction: c = -1); the light spread over it scales
            // band l by capBandFactors (illumination/spherical_harmonics.h).
            float c = dist > r ? sqrt(1.0 - (r / dist) * (r / dist)) : -1.0;
            float f1 = 0.5 * (1.0 + c), f2 = c * f1, f3 = (5.0 * c * c - 1.0) * (1.0 + c) / 8.0;
            y.g0 *= vec4(1.0, f1, f1, f1);
            y.g1 *= f2;
            y.g2 *= vec4(f2, f3, f3, f3);
            y.g3 *= f3;
        }
        radiance += lights[i].color.rgb * clamp(shDot(v, y), 0.0, 1.0);
    }
    return color * max(radiance, vec3(0.0));
}
