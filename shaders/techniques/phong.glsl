// phong: gradient-based Blinn-Phong (Levoy 1988; survey eq. 7-10):
//   s = c * (La ka + sum_l Ll (kd max(n.wi, 0) + ks max(n.h, 0)^shininess))
// with n = -g / |g| for the opacity gradient g, h the normalised half vector
// of wi and wo (lightsOnGradient, shaders/common.glsl). Where |g| * delta_ref
// is below kMinGradient the sample has no normal and gets the ambient term
// only. g is one of two (--phong-gradient, illumination/phong.cpp):
//   sample: grad alpha(f) by central differences at the sample, from the
//           32 texels of the sample's cell and its six shifted ones
//           (stencilDifferences, shaders/common.glsl);
//   voxel:  the same central differences at the voxel centres, kept per
//           resident brick in the gradient cache (shaders/gradient_update.comp)
//           and interpolated trilinearly like the volume (one cell's fetch).
// Reference: tests/reference/ (written from docs/rendering.md).
layout(constant_id = 1) const uint kPhongVoxelGradient = 0u;
// voxel: the alpha differences d as codes 32767 (1 + d), and the atlas texel;
// R16G16B16A16_UNORM (gradient_update.comp)
layout(binding = 9) uniform sampler3D gradientCache;

// voxel: the cell's interpolated differences, fetched with the data value.
vec3 cellDifferences;
// sample: the cell's entry, brick and texels, for the gradient's stencil.
uint cellEntry;
vec3 cellPosition;
uvec3 cellBrick;
CellTexels cellTexels;

// The data value of a resident cell (raycast.glsl, SVI_CELL_VALUE): in voxel
// mode from the gradient cache, which keeps each voxel's atlas code beside
// its differences, so that one fetch of eight texels serves both (two
// fetches were 20 % of the frame); in sample mode the cell's texels are kept
// for the gradient (stencilDifferences, shaders/common.glsl).
float phongCellValue(SlotCell cell, uint e, vec3 pc, uvec3 b0) {
    if (kPhongVoxelGradient == 0u) {
        cellEntry = e;
        cellPosition = pc;
        cellBrick = b0;
        cellTexels = fetchCell(atlas, cell.i0);
        return trilinear(cellTexels, cell.t);
    }
    vec4 c = fetchTrilinear4(gradientCache, cell.i0, cell.t);
    cellDifferences = (c.xyz * 65535.0 - 32767.0) / 32767.0;
    return c.w;
}
#define SVI_CELL_VALUE phongCellValue
// sample: the gradient's stencil is worth shading only the samples that show.
#define SVI_SHADE_SHOWN_ONLY (kPhongVoxelGradient == 0u)

vec3 shade(vec3 color, vec3 xWorld, vec3 pIndex, vec3 toEye, SlotCell cell) {
    vec3 radiance = frame.ambient.rgb * frame.material.x;
    if (frame.image.w == 0u) return color * radiance;
    vec3 g = worldGradient(kPhongVoxelGradient != 0u ? cellDifferences : stencilDifferences(cellPosition, cellEntry, cellBrick, cell, cellTexels));
    return color * (radiance + lightsOnGradient(g, xWorld, toEye));
}
