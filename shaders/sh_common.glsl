// sh's shader half that the update pass and the frame share: the real SH
// basis (the polynomials of illumination/sh.cpp), the coarse cache grid on
// the atlas's slot grid, and reading a texel's coefficients.
#include "shared/sh_params.h"

void shBasis(vec3 w, out float y[16]) {
    float x = w.x, yy = w.y, z = w.z;
    y[0] = 0.28209479177387814;
    y[1] = 0.4886025119029199 * yy;
    y[2] = 0.4886025119029199 * z;
    y[3] = 0.4886025119029199 * x;
    y[4] = 1.0925484305920792 * x * yy;
    y[5] = 1.0925484305920792 * yy * z;
    y[6] = 0.31539156525252005 * (3.0 * z * z - 1.0);
    y[7] = 1.0925484305920792 * x * z;
    y[8] = 0.5462742152960396 * (x * x - yy * yy);
    y[9] = 0.5900435899266435 * yy * (3.0 * x * x - yy * yy);
    y[10] = 2.890611442640554 * x * yy * z;
    y[11] = 0.4570457994644658 * yy * (5.0 * z * z - 1.0);
    y[12] = 0.3731763325901154 * z * (5.0 * z * z - 3.0);
    y[13] = 0.4570457994644658 * x * (5.0 * z * z - 1.0);
    y[14] = 1.445305721320277 * z * (x * x - yy * yy);
    y[15] = 0.5900435899266435 * x * (x * x - 3.0 * yy * yy);
}

// The cache's cell for an atlas cell: slot coordinate u (apron at 0) maps
// to texel coordinate c = (u - 1 - (s - 1)/2) / s + 1, texel j sitting at
// the centre of the s^3 slot voxels from 1 + s (j - 1). At s = 1 it is the
// atlas cell itself.
SlotCell shCell(ShGrid g, SlotCell cell) {
    float s = float(g.grid.x);
    int E = int(g.grid.y);
    vec3 u = vec3(cell.i0 - cell.slot * int(frame.atlasLayout.z)) + cell.t;
    vec3 c = (u - 1.0 - 0.5 * (s - 1.0)) / s + 1.0;
    vec3 fl = clamp(floor(c), vec3(0.0), vec3(float(E - 2)));
    SlotCell r;
    r.t = clamp(c - fl, 0.0, 1.0);
    r.i0 = cell.slot * E + ivec3(fl);
    r.slot = cell.slot;
    return r;
}

vec4 fetchTrilinear4(sampler3D img, ivec3 i0, vec3 t) {
    vec4 c000 = texelFetch(img, i0, 0), c100 = texelFetch(img, i0 + ivec3(1,0,0), 0);
    vec4 c010 = texelFetch(img, i0 + ivec3(0,1,0), 0), c110 = texelFetch(img, i0 + ivec3(1,1,0), 0);
    vec4 c001 = texelFetch(img, i0 + ivec3(0,0,1), 0), c101 = texelFetch(img, i0 + ivec3(1,0,1), 0);
    vec4 c011 = texelFetch(img, i0 + ivec3(0,1,1), 0), c111 = texelFetch(img, i0 + ivec3(1,1,1), 0);
    return mix(mix(mix(c000, c100, t.x), mix(c010, c110, t.x), t.y), mix(mix(c001, c101, t.x), mix(c011, c111, t.x), t.y), t.z);
}

// The K coefficients at a cache cell, from up to four RGBA layers (the
// coefficients beyond K read 0).
void shCoefficients(ShGrid g, sampler3D l0, sampler3D l1, sampler3D l2, sampler3D l3, SlotCell c, out float v[16]) {
    vec4 a = fetchTrilinear4(l0, c.i0, c.t), b = vec4(0.0), d = vec4(0.0), e = vec4(0.0);
    if (g.grid.z > 1u) b = fetchTrilinear4(l1, c.i0, c.t);
    if (g.grid.z > 2u) d = fetchTrilinear4(l2, c.i0, c.t);
    if (g.grid.z > 3u) e = fetchTrilinear4(l3, c.i0, c.t);
    float k = g.scale.x;
    for (int i = 0; i < 4; ++i) {
        v[i] = a[i] * k;
        v[4 + i] = b[i] * k;
        v[8 + i] = d[i] * k;
        v[12 + i] = e[i] * k;
    }
}
