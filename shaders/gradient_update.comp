#version 460
// phong's gradient-cache pass (--phong-gradient voxel): for every voxel of
// a batch of resident slots (apron included, so neighbouring slots
// interpolate alike) the central differences of the opacity the ray caster
// would take at the voxel's centre, alpha(p + h e_a) - alpha(p - h e_a) per
// index axis a (opacityDifferences, shaders/common.glsl), through the page
// table, so differences at a brick's faces read its neighbours. The frame
// interpolates them trilinearly and maps them to world space.
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"

#include "slot_pass.glsl"

vec4 slotValue(vec3 p0, ivec3 v, uint m) { return vec4(opacityDifferences(p0), 0.0); }
