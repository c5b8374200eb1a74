#version 460
// Piecewise integration's chaining pass (Hernell, Ljung, Ynnerman 2008;
// survey eq. 35): the transmittance from each voxel to the light as the
// product of the segment transmittances cached along the way,
//   T_l(x) = prod_n T_seg(x + n L w_l),   n = 0, 1, ... while inside the volume
//                                         (and, for a point light, while n L < |p_l - x|),
// with T_seg(y) the transmittance from y over the next L towards the light
// (the first pass: ao_update.comp with the one direction w_l, Dirac form,
// radius L; for a point light over min(L, |p_l - y|), so the last link ends
// at the light). On the line from x to a point light every point sees the
// light in the same direction: the chain is straight for both kinds.
// T_seg is read trilinearly from its cache through the page table; a point
// in a brick the transfer function makes invisible has
// T_seg = 1, exact while L is at most a brick: the segment then stays in
// the invisible brick's neighbourhood, transparent by definition. With
// kSlotRgba (in-scattering, --pwi-scatter) the chain composites the
// segments' emission too: S(x) = sum_n (prod_{k<n} T_seg,k) E_seg,n.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"
#include "slot_pass.glsl"

layout(binding = 9) uniform sampler3D segmentCache;
layout(std140, binding = 10) uniform PwiBlock {
    vec4 toLight;  // directional: xyz the level-0 index displacement per world unit towards the light; w: L (world)
    vec4 light;    // w = 1: a point light at level-0 index position xyz (toLight.xyz unused); w = 0: directional
} pwi;

// x: T_seg, yzw: the segment's emission E_seg (kSlotRgba; else 0).
vec4 segmentAt(vec3 q) {
    vec3 pc; uvec3 b0;
    uint e = pageEntry(q, pc, b0);
    if ((e & kPageVisibleBit) == 0u || (e & kPageSlotMask) == 0u) return vec4(1.0, 0.0, 0.0, 0.0);
    ivec3 i0; vec3 t;
    slotCell(e, pc, b0, i0, t);
    return kSlotRgba != 0u ? fetchTrilinear4(segmentCache, i0, t) : vec4(fetchTrilinear(segmentCache, i0, t), vec3(0.0));
}

// x: T_l; yzw: the in-scattered light S = sum_n (prod_{k<n} T_seg,k) E_seg,n,
// the emission of the whole shadow ray composited front to back.
vec4 slotValue(vec3 p0, ivec3 v, uint m) {
    float L = pwi.toLight.w;
    vec3 dq = pwi.toLight.xyz;
    float links = 1e30;  // directional: until the chain leaves the volume box
    if (pwi.light.w != 0.0) {
        vec3 d = pwi.light.xyz - p0;
        float dist = worldLength(d);
        if (dist < 1e-6) return vec4(1.0, vec3(0.0));
        dq = d / dist;
        links = ceil(dist / L - 1e-6);
    }
    vec3 step = dq * L;
    float T = 1.0, n = 0.0;
    vec3 S = vec3(0.0);
    // The chain also ends where it leaves the volume box (step is not zero: A and w_l are).
    [[dont_unroll]] for (vec3 q = p0; n < links && insideVolume(q); q += step, n += 1.0) {
        vec4 seg = segmentAt(q);
        if (kSlotRgba != 0u) S += T * seg.yzw;
        T *= seg.x;
    }
    return vec4(T, S);
}
