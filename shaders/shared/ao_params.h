// Parameters of the local-ambient-occlusion update pass (shaders/ao_update.comp),
// shared by GLSL and C++ like frame_params.h (which it needs included first).
//
// Bindings of the update pass, beside those of every slot pass
// (illumination/slot_cache.h: 0, 1, 2, 6, 8, 11 batch, 13 output):
//   10 uniform  AoParams (std140)
//   12 buffer   vec4[]   directions: xyz the level-0 index displacement per world unit
//                        along a unit world direction
//   14 sampler3D         ao_update_far only (lao's --ao-far): the far field, a coarser store
//                        level, whole and dense, in the atlas's codes, one texel more per
//                        axis (the last repeats the border)
// Ray caster with the lao technique:
//   9  sampler3D         the cache: R16 UNORM, the atlas's slot grid and extent
#ifndef SVI_SHADERS_SHARED_AO_PARAMS_H
#define SVI_SHADERS_SHARED_AO_PARAMS_H

#ifdef __cplusplus
namespace svi::gpu {
#endif

// Ambient-occlusion forms (Hernell et al. 2010; survey eq. 11-12).
SVI_CONST(uint, kAoVolumetric, 0u);  // g_A = 1 / (R - a): light emitted all along each ray
SVI_CONST(uint, kAoDirac, 1u);       // light only at the neighbourhood's boundary

struct AoParams {
    vec4 ray;     // x: offset a, y: radius R, z: step, all world units; w: delta_ref
    uvec4 count;  // x: directions, y: segments per direction (up to the far distance, if any), z: form,
                  // w: segments beyond the far distance (read by ao_update_far alone)
    vec4 light;   // w = 1 (pwi's segments to a point light): xyz its level-0 index position; the
                  // one ray of each voxel goes towards it over min(R, its distance), in as many
                  // segments as that takes, and the directions buffer is not read. w = 0: the directions
    vec4 far;     // with a far zone: x the far distance D, y the far step, both world units;
                  // z 2^L for the far field's level L; w unused
};

#ifdef __cplusplus
}  // namespace svi::gpu
#endif

#endif
