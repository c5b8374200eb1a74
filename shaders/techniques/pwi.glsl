// pwi: piecewise integration of the light's transmittance (Hernell, Ljung,
// Ynnerman 2008; survey eq. 35), single scattering from one directional or
// point light, no gradient term:
//   s = c * (La ka + Ll T_l(x) p(cos theta))
// with T_l read from the technique's cache (illumination/pwi.cpp; filled by
// ao_update.comp and pwi_chain.comp) through the same page entry and
// weights as the volume, and p the Henyey-Greenstein phase normalised so
// that the isotropic phase is 1, theta the angle between the direction the
// light travels at x and the direction towards the eye. A point light is
// not attenuated with distance (as in phong). Reference: tests/reference/.
// With kScatter (--pwi-scatter W > 0) the cache holds the in-scattered
// light S beside T_l, the emission of the medium along the shadow ray
// composited towards x (the paper's first-order in-scattering treated as
// emission), and the light adds W Ll S:
//   s = c * (La ka + Ll (T_l(x) p(cos theta) + W S(x)))
layout(binding = 9) uniform sampler3D lightCache;
layout(constant_id = 1) const uint kScatter = 0u;

float phase(vec3 xWorld, vec3 toEye) {
    float g = frame.medium.x;
    if (g == 0.0) return 1.0;
    vec3 travel = lights[0].position.xyz;  // directional: the host normalises it
    if (lights[0].position.w != 0.0) {
        vec3 d = xWorld - lights[0].position.xyz;
        float dist = length(d);
        if (dist < 1e-6) return 1.0;  // at the light: no direction
        travel = d / dist;
    }
    float k = 1.0 + g * g - 2.0 * g * dot(travel, toEye);
    return (1.0 - g * g) / (k * sqrt(k));
}

vec3 shade(vec3 color, vec3 xWorld, vec3 pIndex, vec3 toEye, SlotCell cell) {
    vec4 L = kScatter != 0u ? fetchTrilinear4(lightCache, cell.i0, cell.t)
                            : vec4(fetchTrilinear(lightCache, cell.i0, cell.t), vec3(0.0));
    return color * (frame.ambient.rgb * frame.material.x +
                    lights[0].color.rgb * (L.x * phase(xWorld, toEye) + frame.medium.y * L.yzw));
}
