#version 460
// sh's update pass (Kronander et al. 2012; survey section 4.5): for every
// texel of a batch of resident slots' coefficient caches (the coarse grid of
// sh_common.glsl, apron texels included), the visibility projected onto
// the SH basis over N spherical Fibonacci directions w_i,
//   V_k(x) = (4 pi / N) sum_i V(x, w_i) Y_k(w_i),
// with V one of
//   local:  T(x, x + R w_i), marched like lao's Dirac form (segments of the
//           step from 0, the opacity at the texel's offset j in each);
//   global: prod_n clamp(V_L(x + n R w_i, w_i), 0, 1) while the point is in
//           the volume: piecewise integration (Hernell et al. 2008) of the
//           local visibility's expansion V_L(y, w) = sum_k V_k^L(y) Y_k(w),
//           read from the local cache's nearest texel; a point in a brick the
//           transfer function makes invisible has V_L = 1 (R is at most a
//           brick, as pwi's L).
// Each direction's ray starts at its own point of the texel's footprint
// (the s^3 level voxels it stands for): x + s (h_i - 1/2) in level voxels,
// h_i three hashes of the texel and i, so that the sum also averages the
// visibility over the footprint. Sampled at the centre only, a coarse grid
// aliases thin shells (a one-voxel scalp) into moire rings.
// Stored divided by sqrt(4 pi) (the bound of |V_k| for V in [0, 1]) as snorm
// 8 or 16 bits, four coefficients to an RGBA layer.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"
#include "sh_common.glsl"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;
layout(std430, binding = 11) readonly buffer SlotBlock { uvec4 batch[]; };
layout(std430, binding = 13) writeonly buffer SlotOutBlock { uint slotOut[]; };
layout(std140, binding = 10) uniform ShPassBlock { ShPassParams sh; };
layout(std430, binding = 12) readonly buffer DirectionBlock { ShDirection dirs[]; };
layout(binding = 15) uniform sampler3D local0;
layout(binding = 16) uniform sampler3D local1;
layout(binding = 17) uniform sampler3D local2;
layout(binding = 18) uniform sampler3D local3;

float localVisibility(vec3 p0, vec3 dq, float j) {
    float R = sh.ray.x, dt = sh.ray.y, deltaRef = sh.ray.z;
    float T = 1.0;
    [[dont_unroll]] for (uint k = 0u; k < sh.count.y; ++k) {
        float s0 = float(k) * dt;
        float seg = min(dt, R - s0);
        T *= exp(-sigmaT(opacityInside(p0 + (s0 + j * seg) * dq), deltaRef) * seg);
    }
    return T;
}

// V_L(q, w): the local cache's expansion at q in direction w (basis y), at
// the nearest texel. Trilinear costs 8 fetches per layer and step: the
// default scene's update took 15.5-16.7 s with it and 8.0 s with nearest
// (back to back), at errors against the exact integral that differ by
// -0.01 to +0.008 (docs/rendering.md, "sh").
float localExpansion(vec3 q, Sh16 y) {
    vec3 pc; uvec3 b0;
    uint e = pageEntry(q, pc, b0);
    if ((e & kPageVisibleBit) == 0u || (e & kPageSlotMask) == 0u) return 1.0;
    Sh16 v = shCoefficientsNearest(sh.cache, local0, local1, local2, local3, shCell(sh.cache, cellAt(brickSlot(e, b0), pc)));
    return clamp(shDot(v, y), 0.0, 1.0);
}

float globalVisibility(vec3 p0, vec3 dq, uint d) {
    vec3 step = dq * sh.ray.x;
    Sh16 y = Sh16(dirs[d].basis[0], dirs[d].basis[1], dirs[d].basis[2], dirs[d].basis[3]);
    float T = 1.0;
    [[dont_unroll]] for (vec3 q = p0; insideVolume(q) && T > 1e-5; q += step) T *= localExpansion(q, y);
    return T;
}

void main() {
    uint E = sh.cache.grid.y;
    uint texels = E * E * E;
    uint t = gl_GlobalInvocationID.x, b = gl_GlobalInvocationID.y;
    if (t >= texels) return;
    uvec4 s = batch[b];
    uint level = s.y;
    uvec3 brick = uvec3(s.z, s.w & 0xFFFFu, s.w >> 16u);
    ivec3 j = ivec3(blockTexel(t, E));
    float sp = float(sh.cache.grid.x), scale = float(1u << level);
    vec3 dims = vec3(frame.levelDims[level].xyz);
    vec3 v = clamp(vec3(brick * frame.volumeDims.w) + sp * (vec3(j) - 1.0) + 0.5 * (sp - 1.0), vec3(0.0), dims - 1.0);
    vec3 p0 = scale * v + 0.5 * (scale - 1.0);
    float jit = voxelJitter(ivec3(floor(v)), level);

    vec4 c[4] = vec4[4](vec4(0.0), vec4(0.0), vec4(0.0), vec4(0.0));
    uint seed = pcgHash(uint(v.x) + 7919u * uint(v.z) + 104729u * uint(v.y) + 15485863u * level);
    [[dont_unroll]] for (uint d = 0u; d < sh.count.x; ++d) {
        vec3 dq = dirs[d].index.xyz;
        vec3 h = vec3(uvec3(pcgHash(seed + 3u * d), pcgHash(seed + 3u * d + 1u), pcgHash(seed + 3u * d + 2u)) >> 8u) * (1.0 / 16777216.0);
        vec3 q = sp > 1.0 ? scale * clamp(v + sp * (h - 0.5), vec3(0.0), dims - 1.0) + 0.5 * (scale - 1.0) : p0;
        float V = sh.count.z == kShLocal ? localVisibility(q, dq, jit) : globalVisibility(q, dq, d);
        for (int l = 0; l < 4; ++l) c[l] += V * dirs[d].basis[l];
    }
    uint layers = sh.cache.grid.z;
    float norm = sh.ray.w / sh.cache.scale.x;  // (4 pi / N) / sqrt(4 pi)
    uint perLayer = sh.count.w == 8u ? texels : 2u * texels;
    uint base = b * perLayer * layers;
    for (uint l = 0u; l < layers; ++l) {
        vec4 q = c[l] * norm;
        if (sh.count.w == 8u) {
            slotOut[base + l * perLayer + t] = packSnorm4x8(q);
        } else {
            slotOut[base + l * perLayer + 2u * t] = packSnorm2x16(q.xy);
            slotOut[base + l * perLayer + 2u * t + 1u] = packSnorm2x16(q.zw);
        }
    }
}
