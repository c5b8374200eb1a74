#version 460
// The field probe: for each level-0 index position, the value the ray caster
// would sample there (sampleVolume) with the current page table and atlas.
// Renderer::probe runs it; tests use it to check the sampled field itself
// (continuity across bricks of different levels) rather than images of it.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

layout(local_size_x = 64, local_size_y = 1, local_size_z = 1) in;

// Binding 7: the positions (xyz), frame.image.x of them.
layout(std430, binding = 7) readonly buffer ProbeBlock { vec4 probePoints[]; };

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= frame.image.x) return;
    vec3 pc; uvec3 b0;
    uint e = pageEntry(probePoints[i].xyz, pc, b0);
    bool ok = (e & kPageVisibleBit) != 0u && (e & kPageSlotMask) != 0u;
    // x: the value; y: the level of the slot sampled; z: 1 where sampled.
    outColor[i] = vec4(ok ? sampleVolume(e, pc, b0) : 0.0, float((e >> kPageLevelShift) & kPageLevelMask),
                       ok ? 1.0 : 0.0, 0.0);
}
