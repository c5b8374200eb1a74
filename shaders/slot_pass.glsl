// What every slot pass (illumination/slot_cache.h) shares: its batch and
// output bindings, and the voxel an invocation computes. One invocation
// writes two neighbouring voxels of a slot (one packed unorm16 pair of the
// values' x), or with kSlotRgba one voxel's four values (two snorm16 pairs,
// or unorm16 with kSlotUnorm); a slot voxel u is brick voxel u - 1 (the
// apron), clamped at the border like the atlas's aprons, so an apron value
// equals the neighbour's interior one.
layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

layout(constant_id = 1) const uint kSlotRgba = 0u;  // 1: R16G16B16A16 output (SNORM, or UNORM: kSlotUnorm), else R16_UNORM
// 1: only the texels a visible sample of the ray caster reads are computed,
// the others written as 1 (R16) or 0 (RGBA): a cache read by the frame
// alone, lao's and phong's gradients.
layout(constant_id = 2) const uint kSlotReadOnly = 0u;
layout(constant_id = 3) const uint kSlotUnorm = 0u;  // 1: the RGBA output R16G16B16A16_UNORM
// Slot voxels per texel along an axis (a coarser cache, lao's --ao-spacing):
// B / s + 2 texels per slot edge, texel j at the centre of the s^3 voxels
// from brick voxel s (j - 1) (latticeCell in common.glsl). R16 output only.
layout(constant_id = 4) const uint kSlotSpacing = 1u;

// The slot and the texel of it (apron at 0) that slotValue is computing:
// a pass that keeps the slot's own data beside its values reads them there
// (gradient_update.comp).
uint passSlot;
ivec3 passTexel;

layout(std430, binding = 11) readonly buffer SlotBlock { uvec4 batch[]; };
layout(std430, binding = 13) writeonly buffer SlotOutBlock { uint slotOut[]; };

// The pass's values at level-0 index position p0 of voxel v of level m (x
// alone in an R16 cache).
vec4 slotValue(vec3 p0, ivec3 v, uint m);

vec4 slotVoxelValue(uint lin, uvec3 brick, uint level, uint edge) {
    ivec3 dims = ivec3(frame.levelDims[level].xyz);
    float scale = float(1u << level);
    ivec3 u = ivec3(blockTexel(lin, edge));
    passTexel = u;
    if (kSlotSpacing != 1u) {
        float sp = float(kSlotSpacing);
        vec3 c = clamp(vec3(brick * frame.volumeDims.w) + sp * (vec3(u) - 1.0) + 0.5 * (sp - 1.0), vec3(0.0),
                       vec3(dims - 1));
        return slotValue(scale * c + 0.5 * (scale - 1.0), ivec3(floor(c)), level);
    }
    ivec3 v = clamp(ivec3(brick * frame.volumeDims.w) + u - 1, ivec3(0), dims - 1);
    return slotValue(scale * vec3(v) + 0.5 * (scale - 1.0), v, level);
}

// Whether a visible sample of the ray caster reads slot texel `lin`: the
// texel lies in the footprint of a sub-block whose occupancy bit is set
// (render/device_pool.cpp, markOccupancy: sub-block j along an axis reads
// texels [j S, (j + 1) S], the last [(N - 1) S, B + 1]). On a coarser grid
// (kSlotSpacing s > 1) texel j is read through the lattice cells of the
// samples whose slot coordinate lies in [h + s (j - 2), h + s j), h = 1 + (s - 1)/2
// (latticeCell in common.glsl): those in the atlas cells from floor of the
// one to floor of the other, taken one cell wider each side against rounding,
// and their sub-blocks. DevicePool::texelRead mirrors this.
bool texelRead(uint slot, uint lin, uint edge) {
    // S is a power of two: shifts and masks, not integer divisions.
    uint S = frame.volumeDims.w / kSubBlocks, last = kSubBlocks - 1u, sh = findLSB(S);
    uvec3 u = blockTexel(lin, edge);
    uvec3 lo, hi;
    if (kSlotSpacing == 1u) {
        hi = min(u >> sh, uvec3(last));
        bvec3 onEdge = equal(u & (S - 1u), uvec3(0u));
        lo = hi - uvec3(onEdge.x && u.x > 0u && u.x <= last * S, onEdge.y && u.y > 0u && u.y <= last * S,
                        onEdge.z && u.z > 0u && u.z <= last * S);
    } else {
        int sp = int(kSlotSpacing), B = int(frame.volumeDims.w);
        ivec3 j = ivec3(u);
        ivec3 cLo = clamp(sp / 2 + sp * (j - 2) - 1, ivec3(0), ivec3(B));
        ivec3 cHi = clamp(sp / 2 + sp * j + 1, ivec3(0), ivec3(B));
        lo = min(uvec3(cLo) >> sh, uvec3(last));
        hi = min(uvec3(cHi) >> sh, uvec3(last));
    }
    for (uint z = lo.z; z <= hi.z; ++z)
        for (uint y = lo.y; y <= hi.y; ++y)
            for (uint x = lo.x; x <= hi.x; ++x)
                if (subBlockVisible(slot, uvec3(x, y, z))) return true;
    return false;
}

void main() {
    uint edge = kSlotSpacing == 1u ? frame.atlasLayout.z : frame.volumeDims.w / kSlotSpacing + 2u;
    uint texels = edge * edge * edge;
    uint i = gl_GlobalInvocationID.x, b = gl_GlobalInvocationID.y;
    uvec4 s = batch[b];
    uvec3 brick = uvec3(s.z, s.w & 0xFFFFu, s.w >> 16u);
    passSlot = s.x;
    if (kSlotRgba != 0u) {
        if (i >= texels) return;
        vec4 c = kSlotReadOnly != 0u && !texelRead(s.x, i, edge) ? vec4(0.0) : slotVoxelValue(i, brick, s.y, edge);
        slotOut[b * 2u * texels + 2u * i] = kSlotUnorm != 0u ? packUnorm2x16(c.xy) : packSnorm2x16(c.xy);
        slotOut[b * 2u * texels + 2u * i + 1u] = kSlotUnorm != 0u ? packUnorm2x16(c.zw) : packSnorm2x16(c.zw);
        return;
    }
    uint pairs = texels / 2u;
    if (i >= pairs) return;
    if (kSlotReadOnly != 0u && !texelRead(s.x, 2u * i, edge) && !texelRead(s.x, 2u * i + 1u, edge)) {
        slotOut[b * pairs + i] = 0xFFFFFFFFu;
        return;
    }
    vec2 v2 = vec2(slotVoxelValue(2u * i, brick, s.y, edge).x, slotVoxelValue(2u * i + 1u, brick, s.y, edge).x);
    slotOut[b * pairs + i] = packUnorm2x16(v2);
}
