// What every slot pass (illumination/slot_cache.h) shares: its batch and
// output bindings, and the voxel an invocation computes. One invocation
// writes two neighbouring voxels of a slot (one packed unorm16 pair); a slot
// voxel u is brick voxel u - 1 (the apron), clamped at the border like the
// atlas's aprons, so an apron value equals the neighbour's interior one.
layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

layout(std430, binding = 11) readonly buffer SlotBlock { uvec4 batch[]; };
layout(std430, binding = 13) writeonly buffer SlotOutBlock { uint slotOut[]; };

// The pass's value at level-0 index position p0 of voxel v of level m.
float slotValue(vec3 p0, ivec3 v, uint m);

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
        ivec3 v = clamp(ivec3(brick * frame.volumeDims.w) + u - 1, ivec3(0), dims - 1);
        v2[k] = slotValue(scale * vec3(v) + 0.5 * (scale - 1.0), v, level);
    }
    slotOut[b * pairs + pair] = packUnorm2x16(v2);
}
