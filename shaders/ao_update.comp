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
// One invocation writes two neighbouring voxels (one packed unorm16 pair).
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"
#include "shared/ao_params.h"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

layout(std140, binding = 10) uniform AoBlock { AoParams ao; };
layout(std430, binding = 11) readonly buffer SlotBlock { uvec4 batch[]; };
layout(std430, binding = 12) readonly buffer DirectionBlock { vec4 directions[]; };
layout(std430, binding = 13) writeonly buffer AoOutBlock { uint aoOut[]; };

const float kAlphaMax = 0.999999;

float opacityInside(vec3 q) {
    vec3 hi = vec3(frame.volumeDims.xyz) - 0.5;
    if (any(lessThan(q, vec3(-0.5))) || any(greaterThan(q, hi))) return 0.0;
    return opacityAt(q);
}

float ambientAt(vec3 p0, float j) {
    float a = ao.ray.x, R = ao.ray.y, dt = ao.ray.z, deltaRef = ao.ray.w;
    uint segments = ao.count.y;
    float sum = 0.0;
    [[dont_unroll]] for (uint d = 0u; d < ao.count.x; ++d) {
        vec3 dq = directions[d].xyz;
        float T = 1.0, lit = 0.0;
        [[dont_unroll]] for (uint k = 0u; k < segments; ++k) {
            float s0 = a + float(k) * dt;
            float seg = min(dt, R - s0);
            float alpha = opacityInside(p0 + (s0 + j * seg) * dq);
            float sigma = -log(1.0 - min(alpha, kAlphaMax)) / deltaRef;
            float x = sigma * seg, tr = exp(-x);
            // (1 - e^-x) / sigma, without the cancellation of 1 - e^-x in
            // 32-bit floats where x is small (1 - tr is 0 below x ~ 6e-8).
            lit += T * (x < 1e-3 ? seg * (1.0 - 0.5 * x) : (1.0 - tr) / sigma);
            T *= tr;
        }
        sum += ao.count.z == kAoDirac ? T : lit / (R - a);
    }
    return sum / float(ao.count.x);
}

void main() {
    uint edge = frame.atlasLayout.z;
    uint pairs = edge * edge * edge / 2u;
    uint pair = gl_GlobalInvocationID.x, b = gl_GlobalInvocationID.y;
    if (pair >= pairs) return;
    uvec4 s = batch[b];
    uint level = s.y;
    uvec3 brick = uvec3(s.z, s.w & 0xFFFFu, s.w >> 16u);
    ivec3 dims = ivec3(frame.levelDims[level].xyz);
    float scale = float(1u << level);
    vec2 v2;
    for (uint k = 0u; k < 2u; ++k) {
        uint lin = pair * 2u + k;
        ivec3 u = ivec3(lin % edge, (lin / edge) % edge, lin / (edge * edge));
        // Slot voxel u is brick voxel u - 1 (the apron), clamped at the border
        // like the atlas's aprons.
        ivec3 v = clamp(ivec3(brick * frame.volumeDims.w) + u - 1, ivec3(0), dims - 1);
        vec3 p0 = scale * vec3(v) + 0.5 * (scale - 1.0);
        // Each voxel samples its segments at its own offset j (a hash of the
        // voxel, so an apron voxel equals the neighbour's interior one):
        // one offset for all would band thin shells into contour rings.
        v2[k] = ambientAt(p0, jitter(uint(v.x) + 7919u * uint(v.z), uint(v.y) + 104729u * level));
    }
    aoOut[b * pairs + pair] = packUnorm2x16(v2);
}
