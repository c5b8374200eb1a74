// pwi: piecewise integration of the light's transmittance (Hernell, Ljung,
// Ynnerman 2008; survey eq. 35), single scattering from one directional
// light with an isotropic phase (normalised to 1), no gradient term:
//   s = c * (La ka + Ll T_l(x))
// with T_l read from the technique's cache (illumination/pwi.cpp; filled by
// ao_update.comp and pwi_chain.comp) through the same page entry and
// weights as the volume. Reference: tests/reference/.
layout(binding = 9) uniform sampler3D lightCache;

vec3 shade(vec3 color, vec3 xWorld, vec3 pIndex, vec3 toEye, SlotCell cell) {
    return color * (frame.ambient.rgb * frame.material.x + lights[0].color.rgb * fetchTrilinear(lightCache, cell.i0, cell.t));
}
