// lao: local ambient occlusion (Hernell, Ljung, Ynnerman 2007/2010; survey
// eq. 11-12): the ambient light that reaches x through its neighbourhood,
// plus, as in the papers, the gradient diffuse and specular terms of the
// frame's lights (none unless --light gives some):
//   s = c * (La A(x) + sum_l Ll (kd max(n.wi, 0) + ks max(n.h, 0)^shininess))
// with A read from the technique's cache: per resident brick one slot of
// (B+2)^3 values in an image that shares the atlas's slot grid, trilinear
// between voxel centres like the volume itself. shaders/ao_update.comp
// fills it; illumination/lao.cpp owns it. The lights' sum is phong's
// (gradientLights, shaders/common.glsl). Reference: tests/reference/.
layout(binding = 9) uniform sampler3D aoCache;
layout(constant_id = 1) const uint kLaoLights = 0u;  // the frame has lights (illumination/lao.cpp)
// The cache's texel spacing (--ao-spacing): slot voxels per texel along an
// axis; at 1 the cache shares the atlas's cells.
layout(constant_id = 2) const uint kLaoSpacing = 1u;

vec3 shade(vec3 color, vec3 xWorld, vec3 pIndex, vec3 toEye, SlotCell cell) {
    SlotCell c = kLaoSpacing == 1u ? cell : latticeCell(cell, float(kLaoSpacing), int(frame.volumeDims.w / kLaoSpacing + 2u));
    vec3 radiance = frame.ambient.rgb * fetchTrilinear(aoCache, c.i0, c.t);
    if (kLaoLights != 0u) radiance += gradientLights(pIndex, xWorld, toEye);
    return color * radiance;
}
