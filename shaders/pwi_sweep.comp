#version 460
// Piecewise integration out of core: one brick of a level-wide sweep in
// light order (illumination/pwi.cpp, "The light sweep"). The brick's data
// come as a dense neighbourhood of floats (streaming::walkBricks, halo
// enough for a segment; dense_source.glsl), not through the pool, and the light already
// computed upstream as the records of the up to 7 neighbours nearer the
// light. Two passes over the brick's (B + 2)^3 slot texels (apron included,
// texel u at brick voxel u - 1 clamped to the level, as slot_pass.glsl):
//  kSweepChain 0: T_seg(x) = T(x, x + L w_l), ao_update.comp's Dirac ray
//    with the one direction (a point light: towards it, over min(L, its
//    distance)): segments of the step, each sampled at the voxel's own
//    offset (voxelJitter), the medium read as the pool reads it
//    (dense_source.glsl), 0 outside the volume box: the pool's T_seg; with
//    kSweepRgba the segment's emission E_seg beside it (in-scattering,
//    --pwi-scatter);
//  kSweepChain 1: T_l(x) = prod_n T_seg(x + n L w_l) over the links inside
//    the brick's texel range [-1, B]^3 (T_seg trilinear in pass 0's
//    texels; 1 in a brick the transfer function makes invisible), times
//    T_l at the first link point beyond it, trilinear in the record of the
//    neighbour holding it; or, where the chain leaves the volume box or
//    reaches a point light first, nothing more (pwi_chain.comp's T_l, its
//    tail read from upstream). With kSweepRgba the in-scattered light too,
//    S = sum_n (prod_{k<n} T_seg,k) E_seg,n, the tail's S attenuated by the
//    links before it.
// The point beyond lies past the range on the light's side only: a chain
// moves towards the light along every axis, and never passes a point light
// (so along an axis where the light lies within the range it stays in it).
// That neighbour is one of the 7 nearer the light, which the sweep visits
// first; within the range on an axis it is the brick itself's row, whose
// record covers [-1, B] too.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"
#include "dense_source.glsl"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 5) const uint kSweepChain = 0u;
// 1: records of R16G16B16A16 SNORM (T, S), as the pool's cache with in-scattering; else R16 UNORM T.
layout(constant_id = 6) const uint kSweepRgba = 0u;

layout(std140, binding = 20) uniform SweepBlock {
    vec4 toLight;  // directional: xyz the level-0 index displacement per world unit towards the light; w: L (world)
    vec4 light;    // w = 1: a point light at level-0 index position xyz (toLight.xyz unused); w = 0: directional
    vec4 ray;      // x: the step (world), y: delta_ref, w: segments per T_seg (directional)
    uvec4 sizes;   // z: 1 where T_seg = 1 (an invisible brick); w: window records present (bit c)
    uvec4 counts;  // x: most links a chain takes across the texel range
} sw;
// The brick's data: dense_source.glsl (bindings 21 and 25: its codes, origin, level, B and halo).
// (B + 2)^3 texels of pass 0: T_seg, or with kSweepRgba (T_seg, E_seg) each.
layout(std430, binding = 22) buffer SweepSegments { float sweepSegments[]; };
// 8 records of (B + 2)^3 texels (cache-file records: R16 UNORM packed in
// pairs, or with kSweepRgba R16G16B16A16 SNORM, two words a texel): record c
// is the neighbour at offset (c & 1, c >> 1 & 1, c >> 2 & 1) times the
// light's side per axis (record 0, the brick itself, unused).
layout(std430, binding = 23) readonly buffer SweepWindow { uint sweepWindow[]; };
layout(std430, binding = 24) writeonly buffer SweepOut { uint sweepOut[]; };  // the brick's record

uint edge() { return dense.sizes.x + 2u; }
uint texelCount() { return edge() * edge() * edge(); }

// The brick voxel (level coordinates, relative to origin) of texel u.
ivec3 texelVoxel(uint lin) {
    uint E = edge();
    ivec3 u = ivec3(blockTexel(lin, E));
    ivec3 dims = ivec3(frame.levelDims[dense.origin.w].xyz);
    return clamp(dense.origin.xyz + u - 1, ivec3(0), dims - 1) - dense.origin.xyz;
}

// Texel `lin` of a record (T, S; S = 0 without kSweepRgba): record 8 is
// pass 0's (T_seg, E_seg), else window record `record`.
vec4 texelOf(uint record, uint lin) {
    if (record == 8u) {
        if (kSweepRgba == 0u) return vec4(sweepSegments[lin], vec3(0.0));
        return vec4(sweepSegments[4u * lin], sweepSegments[4u * lin + 1u], sweepSegments[4u * lin + 2u],
                    sweepSegments[4u * lin + 3u]);
    }
    if (kSweepRgba == 0u) {
        uint w = sweepWindow[record * (texelCount() / 2u) + (lin >> 1u)];
        return vec4(float((w >> ((lin & 1u) * 16u)) & 0xFFFFu) * (1.0 / 65535.0), vec3(0.0));
    }
    uint base = record * texelCount() * 2u + 2u * lin;
    return vec4(unpackSnorm2x16(sweepWindow[base]), unpackSnorm2x16(sweepWindow[base + 1u]));
}

// Trilinear in (B + 2)^3 texels at brick position p (texel p + 1), clamped.
vec4 trilinearTexels(uint record, vec3 p) {
    int E = int(edge());
    vec3 u = clamp(p + 1.0, vec3(0.0), vec3(E - 1));
    ivec3 i0 = min(ivec3(floor(u)), ivec3(E - 2));
    vec3 t = u - vec3(i0);
    vec4 c[8];
    for (int k = 0; k < 8; ++k) {
        ivec3 i = i0 + ivec3(k & 1, (k >> 1) & 1, (k >> 2) & 1);
        c[k] = texelOf(record, uint(i.x + E * (i.y + E * i.z)));
    }
    vec4 x00 = mix(c[0], c[1], t.x), x10 = mix(c[2], c[3], t.x), x01 = mix(c[4], c[5], t.x), x11 = mix(c[6], c[7], t.x);
    return mix(mix(x00, x10, t.y), mix(x01, x11, t.y), t.z);
}

// Level-0 index position of brick position p.
float levelScale() { return float(1u << uint(dense.origin.w)); }  // 2^level
vec3 level0(vec3 p) { return levelScale() * (vec3(dense.origin.xyz) + p) + 0.5 * (levelScale() - 1.0); }

// Towards the light from level-0 index position p0: the index displacement
// per world unit, and the distance (world) the chain may go.
vec3 towardsLight(vec3 p0, out float dist) {
    dist = 3.0e38;
    if (sw.light.w == 0.0) return sw.toLight.xyz;
    vec3 d = sw.light.xyz - p0;
    dist = worldLength(d);
    return dist < 1e-6 ? vec3(0.0) : d / dist;
}

// (T_seg, E_seg) from texel lin.
vec4 segmentTexel(uint lin) {
    ivec3 v = texelVoxel(lin);
    vec3 p0 = level0(vec3(v));
    float dist;
    vec3 dq = towardsLight(p0, dist);
    if (dist < 1e-6) return vec4(1.0, vec3(0.0));  // a voxel at the light sees it
    float R = min(sw.toLight.w, dist), dt = sw.ray.x, deltaRef = sw.ray.y;
    uint segments = sw.light.w == 0.0 ? uint(sw.ray.w) : uint(ceil(R / dt - 1e-6));
    float j = voxelJitter(dense.origin.xyz + v, uint(dense.origin.w));
    float T = 1.0;
    vec3 E = vec3(0.0);
    [[dont_unroll]] for (uint k = 0u; k < segments; ++k) {
        float sk = float(k) * dt;
        float seg = min(dt, R - sk);
        vec4 medium = mediumOfData(p0 + (sk + j * seg) * dq);
        float x = sigmaT(medium.a, deltaRef) * seg, tr = exp(-x);
        // 1 - e^-x without its cancellation where x is small (ao_update.comp's march).
        if (kSweepRgba != 0u) E += T * (x < 1e-3 ? x * (1.0 - 0.5 * x) : 1.0 - tr) * medium.rgb;
        T *= tr;
    }
    return vec4(T, E);
}

// (T_l, S) from texel lin.
vec4 chainTexel(uint lin) {
    float B = float(dense.sizes.x);
    vec3 p = vec3(texelVoxel(lin));
    float dist;
    vec3 dq = towardsLight(level0(p), dist);
    if (dist < 1e-6) return vec4(1.0, vec3(0.0));
    float L = sw.toLight.w;
    float links = sw.light.w == 0.0 ? 3.0e38 : ceil(dist / L - 1e-6);
    vec3 step = dq * L / levelScale();  // one link, in the level's voxels
    float T = 1.0;
    vec3 S = vec3(0.0);
    [[dont_unroll]] for (uint n = 0u; n < sw.counts.x && float(n) < links; ++n) {
        if (!insideVolume(level0(p))) break;
        bvec3 below = lessThan(p, vec3(-1.0)), above = greaterThan(p, vec3(B));
        if (any(below) || any(above)) {
            uint c = uint(below.x || above.x) | uint(below.y || above.y) << 1u | uint(below.z || above.z) << 2u;
            if ((sw.sizes.w >> c & 1u) == 0u) break;  // not held: none lies there (the host checks)
            vec4 tail = trilinearTexels(c, p - (vec3(above) - vec3(below)) * B);
            S += T * tail.yzw;
            T *= tail.x;
            break;
        }
        if (sw.sizes.z == 0u) {
            vec4 seg = trilinearTexels(8u, p);
            S += T * seg.yzw;
            T *= seg.x;
        }
        p += step;
    }
    return vec4(T, S);
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (kSweepChain == 0u) {
        if (i >= texelCount()) return;
        vec4 s = segmentTexel(i);
        if (kSweepRgba == 0u) {
            sweepSegments[i] = s.x;
        } else {
            for (uint k = 0u; k < 4u; ++k) sweepSegments[4u * i + k] = s[k];
        }
        return;
    }
    if (kSweepRgba != 0u) {
        if (i >= texelCount()) return;
        vec4 c = chainTexel(i);
        sweepOut[2u * i] = packSnorm2x16(c.xy);
        sweepOut[2u * i + 1u] = packSnorm2x16(c.zw);
        return;
    }
    if (i >= texelCount() / 2u) return;
    sweepOut[i] = packUnorm2x16(vec2(chainTexel(2u * i).x, chainTexel(2u * i + 1u).x));
}
