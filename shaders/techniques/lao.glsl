// lao: local ambient occlusion (Hernell, Ljung, Ynnerman 2007/2010; survey
// eq. 11-12), occlusion-only ambient light:
//   s = c * La * A(x)
// with A the fraction of ambient light reaching x through its neighbourhood,
// read from the technique's cache: per resident brick one slot of (B+2)^3
// values in an image that shares the atlas's slot grid, trilinear between
// voxel centres like the volume itself. shaders/ao_update.comp fills it;
// illumination/lao.cpp owns it. Reference: tests/reference/.
layout(binding = 9) uniform sampler3D aoCache;

vec3 shade(vec3 color, vec3 xWorld, vec3 pIndex, vec3 toEye, SlotCell cell) {
    return color * frame.ambient.rgb * fetchTrilinear(aoCache, cell.i0, cell.t);
}
