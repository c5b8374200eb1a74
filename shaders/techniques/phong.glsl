// phong: gradient-based Blinn-Phong (Levoy 1988; survey eq. 7-10):
//   s = c * (La ka + sum_l Ll (kd max(n.wi, 0) + ks max(n.h, 0)^shininess))
// with n = -grad alpha(f) / |grad alpha(f)| by central differences, h the
// normalised half vector of wi and wo (gradientLights, shaders/common.glsl).
// Where |grad alpha| * delta_ref is below kMinGradient the sample has no
// normal and gets the ambient term only.
// Reference: tests/reference/ (written from docs/rendering.md).
vec3 shade(vec3 color, vec3 xWorld, vec3 pIndex, vec3 toEye, SlotCell cell) {
    return color * (frame.ambient.rgb * frame.material.x + gradientLights(pIndex, xWorld, toEye));
}
