#version 460
// phong's gradient-cache pass (--phong-gradient voxel): for every voxel of
// a batch of resident slots (apron included, so neighbouring slots
// interpolate alike) the central differences of the opacity the ray caster
// would take at the voxel's centre, alpha(p + h e_a) - alpha(p - h e_a) per
// index axis a (opacityDifferences, shaders/common.glsl), through the page
// table, so differences at a brick's faces read its neighbours; and beside
// them the voxel's own atlas texel. Written R16G16B16A16_UNORM: each
// difference d as the code 32767 + 32767 d (0 exactly at d = 0, as snorm16
// has it: a (d + 1) / 2 encoding biased every weak gradient towards
// (1, 1, 1) and raised phong's image error 20-fold at level 1), and the
// texel's code exactly (an 8- or 16-bit atlas code is a 16-bit one), so
// that the frame takes the data value from the same fetch as the gradient
// (techniques/phong.glsl).
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

#include "slot_pass.glsl"

vec4 slotValue(vec3 p0, ivec3 v, uint m) {
    float texel = texelFetch(atlas, slotGridCell(passSlot) * int(frame.atlasLayout.z) + passTexel, 0).r;
    return vec4((32767.0 + 32767.0 * opacityDifferences(p0)) / 65535.0, texel);
}
