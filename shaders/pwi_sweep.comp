#version 460
// Piecewise integration out of core: one brick of a level-wide sweep in
// light order (illumination/pwi.cpp, "The light sweep"). The brick's data
// come as a dense neighbourhood of floats (streaming::walkBricks, halo
// enough for a segment), not through the pool, and the light already
// computed upstream as the T_l records of the up to 7 neighbours nearer the
// light. Two passes over the brick's (B + 2)^3 slot texels (apron included,
// texel u at brick voxel u - 1 clamped to the level, as slot_pass.glsl):
//  kSweepChain 0: T_seg(x) = T(x, x + L w_l), ao_update.comp's Dirac ray
//    with the one direction: segments of the step, each sampled at the
//    voxel's own offset (voxelJitter), the opacity trilinear in the level's
//    data then the transfer function, 0 outside the volume box;
//  kSweepChain 1: T_l(x) = prod_n T_seg(x + n L w_l) over the links inside
//    the brick's texel range [-1, B]^3 (T_seg trilinear in pass 0's
//    texels; 1 in a brick the transfer function makes invisible), times
//    T_l at the first link point beyond it, trilinear in the record of the
//    neighbour holding it; or, where the chain leaves the volume box first,
//    nothing more (pwi_chain.comp's T_l, with its tail read from upstream).
// The point beyond lies past the range on the light's side only (a chain
// moves towards the light along every axis), so that neighbour is one of
// the 7 nearer the light, which the sweep visits first; within the range on
// an axis it is the brick itself's row, whose record covers [-1, B] too.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 5) const uint kSweepChain = 0u;

layout(std140, binding = 20) uniform SweepBlock {
    vec4 toLight;  // xyz: level-0 index displacement per world unit towards the light; w: L (world)
    vec4 ray;      // x: the step (world), y: delta_ref, z: 2^level, w: segments per T_seg
    ivec4 origin;  // xyz: the level's voxel at brick voxel 0; w: the level
    uvec4 sizes;   // x: B; y: halo of the data; z: 1 where T_seg = 1 (an invisible brick); w: window records present (bit c)
    uvec4 counts;  // x: most links a chain takes across the texel range
    vec4 value;    // x: the shaders' value per data value (1 / VolumeOnDevice::valueUnit)
} sw;
// (B + 2 halo)^3 values, x fastest, from the level's voxel origin - halo.
layout(std430, binding = 21) readonly buffer SweepData { float sweepData[]; };
layout(std430, binding = 22) buffer SweepSegments { float sweepSegments[]; };  // (B + 2)^3, pass 0's T_seg
// 8 records of (B + 2)^3 R16 texels packed in pairs (a cache-file record):
// record c is the neighbour at offset (c & 1, c >> 1 & 1, c >> 2 & 1) times
// the light's side per axis (record 0, the brick itself, unused).
layout(std430, binding = 23) readonly buffer SweepWindow { uint sweepWindow[]; };
layout(std430, binding = 24) writeonly buffer SweepOut { uint sweepOut[]; };  // (B + 2)^3 R16 texels packed in pairs

uint edge() { return sw.sizes.x + 2u; }

// The brick voxel (level coordinates, relative to origin) of texel u.
ivec3 texelVoxel(uint lin) {
    uint E = edge();
    ivec3 u = ivec3(lin % E, (lin / E) % E, lin / (E * E));
    ivec3 dims = ivec3(frame.levelDims[sw.origin.w].xyz);
    return clamp(sw.origin.xyz + u - 1, ivec3(0), dims - 1) - sw.origin.xyz;
}

// The opacity at level-0 index position q, as the pool samples it
// (common.glsl, BrickSlot: q clamped to the volume's voxel centres, then
// to the level at (q - (s - 1)/2) / s), from the dense data.
float opacityOfData(vec3 q) {
    if (!insideVolume(q)) return 0.0;
    float s = sw.ray.z;
    vec3 levelHi = vec3(frame.levelDims[sw.origin.w].xyz) - 1.0;
    vec3 hi = min(levelHi, (vec3(frame.volumeDims.xyz) - 1.0 - 0.5 * (s - 1.0)) / s);
    vec3 pl = clamp((clamp(q, vec3(0.0), vec3(frame.volumeDims.xyz) - 1.0) - 0.5 * (s - 1.0)) / s, vec3(0.0), hi);
    int E = int(sw.sizes.x + 2u * sw.sizes.y);
    vec3 u = clamp(pl - vec3(sw.origin.xyz - int(sw.sizes.y)), vec3(0.0), vec3(E - 1));
    ivec3 i0 = min(ivec3(floor(u)), ivec3(E - 2));
    vec3 t = u - vec3(i0);
    float c[8];
    for (int k = 0; k < 8; ++k) {
        ivec3 i = i0 + ivec3(k & 1, (k >> 1) & 1, (k >> 2) & 1);
        c[k] = sweepData[i.x + E * (i.y + E * i.z)];
    }
    float x00 = mix(c[0], c[1], t.x), x10 = mix(c[2], c[3], t.x), x01 = mix(c[4], c[5], t.x), x11 = mix(c[6], c[7], t.x);
    return transfer(sw.value.x * mix(mix(x00, x10, t.y), mix(x01, x11, t.y), t.z)).a;
}

float r16At(uint record, uint lin) {
    uint w = sweepWindow[record * (edge() * edge() * edge() / 2u) + (lin >> 1u)];
    return float((w >> ((lin & 1u) * 16u)) & 0xFFFFu) * (1.0 / 65535.0);
}
// Trilinear in (B + 2)^3 texels at brick position p (texel p + 1), clamped:
// record 8, pass 0's T_seg; else that window record's T_l.
float trilinearTexels(uint record, vec3 p) {
    int E = int(edge());
    vec3 u = clamp(p + 1.0, vec3(0.0), vec3(E - 1));
    ivec3 i0 = min(ivec3(floor(u)), ivec3(E - 2));
    vec3 t = u - vec3(i0);
    float c[8];
    for (int k = 0; k < 8; ++k) {
        ivec3 i = i0 + ivec3(k & 1, (k >> 1) & 1, (k >> 2) & 1);
        uint lin = uint(i.x + E * (i.y + E * i.z));
        c[k] = record == 8u ? sweepSegments[lin] : r16At(record, lin);
    }
    float x00 = mix(c[0], c[1], t.x), x10 = mix(c[2], c[3], t.x), x01 = mix(c[4], c[5], t.x), x11 = mix(c[6], c[7], t.x);
    return mix(mix(x00, x10, t.y), mix(x01, x11, t.y), t.z);
}

// Level-0 index position of brick position p.
vec3 level0(vec3 p) { return sw.ray.z * (vec3(sw.origin.xyz) + p) + 0.5 * (sw.ray.z - 1.0); }

float segmentTexel(uint lin) {
    ivec3 v = texelVoxel(lin);
    vec3 p0 = level0(vec3(v));
    float j = voxelJitter(sw.origin.xyz + v, uint(sw.origin.w));
    float L = sw.toLight.w, dt = sw.ray.x, deltaRef = sw.ray.y, T = 1.0;
    [[dont_unroll]] for (uint k = 0u; k < uint(sw.ray.w); ++k) {
        float sk = float(k) * dt;
        float seg = min(dt, L - sk);
        vec3 q = p0 + (sk + j * seg) * sw.toLight.xyz;
        T *= exp(-sigmaT(opacityOfData(q), deltaRef) * seg);
    }
    return T;
}

float chainTexel(uint lin) {
    float B = float(sw.sizes.x);
    vec3 p = vec3(texelVoxel(lin));
    vec3 step = sw.toLight.xyz * sw.toLight.w / sw.ray.z;  // one link, in the level's voxels
    float T = 1.0;
    [[dont_unroll]] for (uint n = 0u; n < sw.counts.x; ++n) {
        if (!insideVolume(level0(p))) return T;
        bvec3 below = lessThan(p, vec3(-1.0)), above = greaterThan(p, vec3(B));
        if (any(below) || any(above)) {
            uint c = uint(below.x || above.x) | uint(below.y || above.y) << 1u | uint(below.z || above.z) << 2u;
            if ((sw.sizes.w >> c & 1u) == 0u) return T;  // not held: none lies there (the host checks)
            vec3 o = vec3(above) - vec3(below);
            return T * trilinearTexels(c, p - o * B);
        }
        if (sw.sizes.z == 0u) T *= trilinearTexels(8u, p);
        p += step;
    }
    return T;
}

void main() {
    uint texels = edge() * edge() * edge();
    uint i = gl_GlobalInvocationID.x;
    if (kSweepChain == 0u) {
        if (i < texels) sweepSegments[i] = segmentTexel(i);
        return;
    }
    if (i >= texels / 2u) return;
    sweepOut[i] = packUnorm2x16(vec2(chainTexel(2u * i), chainTexel(2u * i + 1u)));
}
