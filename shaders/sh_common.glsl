// sh's shader half that the update pass and the frame share: the real SH
// basis (the polynomials of illumination/sh.cpp), the coarse cache grid on
// the atlas's slot grid, and reading a texel's coefficients.
#include "shared/sh_params.h"

// Specialisation constant 1: the cache's RGBA layers (1, 3 or 4). A run-time
// test would not save the fetches: lavapipe runs both sides of a branch.
layout(constant_id = 1) const uint kShLayers = 4u;

// Sixteen coefficients as four vec4s (k = 4 g + component): sums over k
// are four dot products, and no array is indexed at run time (llvmpipe
// keeps such arrays in memory).
struct Sh16 {
    vec4 g0, g1, g2, g3;
};

float shDot(Sh16 a, Sh16 b) { return dot(a.g0, b.g0) + dot(a.g1, b.g1) + dot(a.g2, b.g2) + dot(a.g3, b.g3); }

Sh16 shBasis(vec3 w) {
    float x = w.x, y = w.y, z = w.z;
    Sh16 r;
    r.g0 = vec4(0.28209479177387814, 0.4886025119029199 * y, 0.4886025119029199 * z, 0.4886025119029199 * x);
    r.g1 = vec4(1.0925484305920792 * x * y, 1.0925484305920792 * y * z, 0.31539156525252005 * (3.0 * z * z - 1.0),
                1.0925484305920792 * x * z);
    r.g2 = vec4(0.5462742152960396 * (x * x - y * y), 0.5900435899266435 * y * (3.0 * x * x - y * y),
                2.890611442640554 * x * y * z, 0.4570457994644658 * y * (5.0 * z * z - 1.0));
    r.g3 = vec4(0.3731763325901154 * z * (5.0 * z * z - 3.0), 0.4570457994644658 * x * (5.0 * z * z - 1.0),
                1.445305721320277 * z * (x * x - y * y), 0.5900435899266435 * x * (x * x - 3.0 * y * y));
    return r;
}

// The cache's cell for an atlas cell: latticeCell (shaders/common.glsl) at
// the cache's texel spacing.
SlotCell shCell(ShGrid g, SlotCell cell) { return latticeCell(cell, float(g.grid.x), int(g.grid.y)); }

// The same at the cell's nearest texel: one fetch per layer instead of eight.
Sh16 shCoefficientsNearest(ShGrid g, sampler3D l0, sampler3D l1, sampler3D l2, sampler3D l3, SlotCell c) {
    float k = g.scale.x;
    ivec3 i = c.i0 + ivec3(greaterThan(c.t, vec3(0.5)));
    Sh16 v;
    v.g0 = k * texelFetch(l0, i, 0);
    v.g1 = kShLayers > 1u ? k * texelFetch(l1, i, 0) : vec4(0.0);
    v.g2 = kShLayers > 2u ? k * texelFetch(l2, i, 0) : vec4(0.0);
    v.g3 = kShLayers > 3u ? k * texelFetch(l3, i, 0) : vec4(0.0);
    return v;
}

// The coefficients at a cache cell, from up to four RGBA layers (those
// beyond kShLayers read 0; a layer's unused channels hold 0).
Sh16 shCoefficients(ShGrid g, sampler3D l0, sampler3D l1, sampler3D l2, sampler3D l3, SlotCell c) {
    float k = g.scale.x;
    Sh16 v;
    v.g0 = k * fetchTrilinear4(l0, c.i0, c.t);
    v.g1 = kShLayers > 1u ? k * fetchTrilinear4(l1, c.i0, c.t) : vec4(0.0);
    v.g2 = kShLayers > 2u ? k * fetchTrilinear4(l2, c.i0, c.t) : vec4(0.0);
    v.g3 = kShLayers > 3u ? k * fetchTrilinear4(l3, c.i0, c.t) : vec4(0.0);
    return v;
}
