#version 460
// The local-ambient-occlusion update pass: for every voxel of a batch of
// resident slots (apron included, so neighbouring slots interpolate alike)
//   A(x) = 1/N sum_i  1/(R - a) int_a^R T(x + a w_i, x + s w_i) ds   (volumetric)
//   A(x) = 1/N sum_i  T(x + a w_i, x + R w_i)                         (Dirac)
// over N well-spread directions w_i (survey eq. 11-12). Each ray is cut into
// segments of the step, the last one shorter; the opacity is sampled at a
// per-voxel offset j in each segment through the page table (so rays cross
// brick borders) and taken constant over it, which makes the segment's integral of T exact:
// T0 (1 - exp(-sigma dt)) / sigma (T0 dt where sigma is 0). Outside the volume box the medium is empty.
// With a far distance D (lao's --ao-far) the rays beyond D sample a whole
// coarser level instead, in segments 2^L times longer. With SVI_DENSE_SOURCE
// the medium comes from the brick's dense neighbourhood (dense_source.glsl).
// With kSlotRgba (pwi's in-scattering) the emission of the ray's medium
// towards x is written beside it (slotValue).
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"
#include "shared/ao_params.h"

#include "slot_pass.glsl"
#ifdef SVI_DENSE_SOURCE
#include "dense_source.glsl"
#endif

layout(std140, binding = 10) uniform AoBlock { AoParams ao; };
layout(std430, binding = 12) readonly buffer DirectionBlock { vec4 directions[]; };

#ifdef SVI_AO_FAR
layout(binding = 14) uniform sampler3D farField;

// The opacity of the far field, a whole coarser level L (2^L = ao.far.z),
// at level-0 index position q: the field every level shows (docs/rendering.md,
// "Sampling"): q clamped to the level-0 voxel centres, at (q - (2^L - 1)/2) / 2^L
// in level L, trilinear there, clamped to the level. 0 outside the volume box.
float farOpacity(vec3 q) {
    if (!insideVolume(q)) return 0.0;
    float s = ao.far.z;
    vec3 hi = vec3(textureSize(farField, 0)) - 2.0;  // the last texel per axis repeats the border
    vec3 u = clamp((clamp(q, vec3(0.0), vec3(frame.volumeDims.xyz) - 1.0) - 0.5 * (s - 1.0)) / s, vec3(0.0), hi);
    vec3 fl = floor(u);
    return transfer(frame.decode.x + frame.decode.y * fetchTrilinear(farField, ivec3(fl), u - fl)).a;
}
#else
float farOpacity(vec3 q) { return 0.0; }  // not called: without a far zone march's `far` is false
#endif

// The medium at q within the far distance: through the page table, or in
// the module that reads the brick's data as a dense neighbourhood
// (ao_update_dense, SVI_DENSE_SOURCE: lao in a streaming pool, whose slots
// then do not depend on what else is resident).
#ifdef SVI_DENSE_SOURCE
vec4 nearMedium(vec3 q) { return mediumOfData(q); }
#else
vec4 nearMedium(vec3 q) { return kSlotRgba != 0u ? rgbaInside(q) : vec4(0.0, 0.0, 0.0, opacityInside(q)); }
#endif

// One stretch [s0, s1] of a ray from p0 along dq (index displacement per
// world unit) in `segments` segments of dt, the last one shorter, with T the
// transmittance from the ray's start carried in and out: the integral of T
// over it, and in E the light its medium emits towards p0,
// E += sum_k T_k (1 - e^(-sigma_k dt_k)) c_k (the ray caster's compositing;
// pwi's in-scattering). `far`: the opacity from the far field, else through
// the page table.
float march(vec3 p0, vec3 dq, float s0, float s1, float dt, uint segments, float j, bool far, inout float T,
            inout vec3 E) {
    float deltaRef = ao.ray.w;
    float lit = 0.0;
    [[dont_unroll]] for (uint k = 0u; k < segments; ++k) {
        float sk = s0 + float(k) * dt;
        float seg = min(dt, s1 - sk);
        // The colour only where the cache keeps the emission (kSlotRgba,
        // folded at pipeline creation): lao's rays take the opacity alone.
        vec3 q = p0 + (sk + j * seg) * dq;
        vec4 medium = far ? vec4(0.0, 0.0, 0.0, farOpacity(q)) : nearMedium(q);
        float sigma = sigmaT(medium.a, deltaRef);
        float x = sigma * seg, tr = exp(-x);
        // 1 - e^-x, without its cancellation in 32-bit floats where x is
        // small (1 - tr is 0 below x ~ 6e-8).
        float absorbed = x < 1e-3 ? x * (1.0 - 0.5 * x) : 1.0 - tr;
        lit += T * (x < 1e-3 ? seg * (1.0 - 0.5 * x) : absorbed / sigma);
        if (kSlotRgba != 0u) E += T * absorbed * medium.rgb;
        T *= tr;
    }
    return lit;
}

// One ray over [a, R]: its transmittance T (the Dirac form), the integral of
// T over it, and its emission E. `segments` of the step reach R, or in the
// module with a far zone (ao_update_far, SVI_AO_FAR: lao's --ao-far) the far
// distance D = ao.far.x; beyond D, ao.count.w segments of the far step
// sample the far field (the paper's coarser levels farther from x). A module
// of its own: on lavapipe the far stretch's code, even disabled by a
// constant, made the plain update 10-25 % slower, and one loop choosing
// per segment made the far zone slower than none (a branch runs both sides
// under masks).
float rayIntegral(vec3 p0, vec3 dq, float a, float R, uint segments, float j, out float T, out vec3 E) {
    T = 1.0;
    E = vec3(0.0);
#ifdef SVI_AO_FAR
    float lit = march(p0, dq, a, ao.far.x, ao.ray.z, segments, j, false, T, E);
    return lit + march(p0, dq, ao.far.x, R, ao.far.y, ao.count.w, j, true, T, E);
#else
    return march(p0, dq, a, R, ao.ray.z, segments, j, false, T, E);
#endif
}

// The transmittance from p0 over min(R, distance) towards the point light
// (a voxel at the light sees it unoccluded), and the ray's emission E.
float towardsPointLight(vec3 p0, float j, out vec3 E) {
    E = vec3(0.0);
    vec3 d = ao.light.xyz - p0;
    float dist = worldLength(d);
    if (dist < 1e-6) return 1.0;
    float R = min(ao.ray.y, dist), T;
    rayIntegral(p0, d / dist, 0.0, R, uint(ceil(R / ao.ray.z - 1e-6)), j, T, E);
    return T;
}

// A, and the emission E of the last direction's ray (pwi's one direction).
float ambientAt(vec3 p0, float j, out vec3 E) {
    if (ao.light.w != 0.0) return towardsPointLight(p0, j, E);
    float a = ao.ray.x, R = ao.ray.y;
    float sum = 0.0;
    [[dont_unroll]] for (uint d = 0u; d < ao.count.x; ++d) {
        float T;
        float lit = rayIntegral(p0, directions[d].xyz, a, R, ao.count.y, j, T, E);
        sum += ao.count.z == kAoDirac ? T : lit / (R - a);
    }
    return sum / float(ao.count.x);
}

// Each voxel samples its segments at its own offset: one offset for all
// would band thin shells into contour rings. x: A (pwi: T_seg); yzw: E.
vec4 slotValue(vec3 p0, ivec3 v, uint m) {
    vec3 E;
    float A = ambientAt(p0, voxelJitter(v, m), E);
    return vec4(A, E);
}
