#version 460
// Piecewise integration's chaining pass (Hernell, Ljung, Ynnerman 2008;
// survey eq. 35): the transmittance from each voxel to the light as the
// product of the segment transmittances cached along the way,
//   T_l(x) = prod_n T_seg(x + n L w_l),   n = 0, 1, ... while inside the volume,
// with T_seg(y) the transmittance from y over the next L towards the light
// (the first pass: ao_update.comp with the one direction w_l, Dirac form,
// radius L). T_seg is read trilinearly from its cache through the page
// table; a point in a brick the transfer function makes invisible has
// T_seg = 1, exact while L is at most a brick: the segment then stays in
// the invisible brick's neighbourhood, transparent by definition.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"
#include "slot_pass.glsl"

layout(binding = 9) uniform sampler3D segmentCache;
layout(std140, binding = 10) uniform PwiBlock {
    vec4 toLight;  // xyz: level-0 index displacement per world unit towards the light; w: L (world)
} pwi;

float segmentAt(vec3 q) {
    vec3 pc; uvec3 b0;
    uint e = pageEntry(q, pc, b0);
    if ((e & kPageVisibleBit) == 0u || (e & kPageSlotMask) == 0u) return 1.0;
    ivec3 i0; vec3 t;
    slotCell(e, pc, b0, i0, t);
    return fetchTrilinear(segmentCache, i0, t);
}

float slotValue(vec3 p0, ivec3 v, uint m) {
    vec3 step = pwi.toLight.xyz * pwi.toLight.w;
    float T = 1.0;
    // The chain ends where it leaves the volume box (step is not zero: A and w_l are).
    [[dont_unroll]] for (vec3 q = p0; insideVolume(q); q += step) T *= segmentAt(q);
    return T;
}
