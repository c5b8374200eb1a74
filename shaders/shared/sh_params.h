// sh's parameter blocks (illumination/sh.cpp), shared by GLSL and C++.
#ifndef SVI_SHADERS_SHARED_SH_PARAMS_H
#define SVI_SHADERS_SHARED_SH_PARAMS_H

#ifdef __cplusplus
namespace svi::gpu {
#endif

SVI_CONST(uint, kShLocal, 0u);   // visibility over the neighbourhood of radius R
SVI_CONST(uint, kShGlobal, 1u);  // the local visibility chained to the volume's boundary

// Where a coefficient cache's texels sit and how they are stored: both
// blocks carry it.
struct ShGrid {
    uvec4 grid;  // x: spacing s (slot voxels per texel), y: texels per slot edge (B/s + 2), z: RGBA layers, w: coefficients K
    vec4 scale;  // x: the stored value's scale (coefficient = stored * x); yzw unused
};

// The update pass (shaders/sh_visibility.comp).
struct ShPassParams {
    ShGrid cache;
    vec4 ray;     // x: radius R, y: step, z: delta_ref (world units); w: 4 pi / N
    uvec4 count;  // x: directions N, y: steps per direction, z: mode (kShLocal, kShGlobal), w: 8 or 16 bits
};

// One of the N directions: A^-1 w (index displacement per world unit) and Y_k(w).
struct ShDirection {
    vec4 index;
    vec4 basis[4];
};

// The frame: the light's coefficients per colour channel, divided by 4 pi
// (shading is (1 / 4 pi) sum_k V_k L_k; isotropic phase): L_k of red in
// component k % 4 of red[k / 4], 0 from the cache's K on.
struct ShLightParams {
    ShGrid cache;
    vec4 red[4], green[4], blue[4];
};

#ifdef __cplusplus
}  // namespace svi::gpu
#endif

#endif
