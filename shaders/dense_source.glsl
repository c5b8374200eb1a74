// A brick's data as a dense neighbourhood (streaming::walkBricks: the brick
// and `halo` voxels of its level around it, the volume's border repeated),
// in the atlas's codes, read exactly as the pool reads its slots: the update
// passes that walk the store out of core take the medium here instead of
// through the page table (pwi's light sweep, pwi_sweep.comp; lao in a
// streaming pool, ao_update.comp with SVI_DENSE_SOURCE). Include after
// common.glsl.
layout(std140, binding = 25) uniform DenseBlock {
    ivec4 origin;  // xyz: the level's voxel at brick voxel 0; w: the level
    uvec4 sizes;   // x: B; y: the halo
} dense;
// (B + 2 halo)^3 codes from the level's voxel origin - halo (illumination::DenseNeighbourhood).
layout(binding = 21) uniform sampler3D denseData;

// Colour and opacity at level-0 index position q, bit for bit what the pool
// gives a resident pool of this level (rgbaInside: the page entry, the slot
// cell and the eight fetches of common.glsl, with the slot's texels found in
// the neighbourhood: slot texel u of level-0 brick b0 is the level's voxel
// (b0 >> level) B + u - 1); 0 outside the volume box.
vec4 mediumOfData(vec3 q) {
    if (!insideVolume(q)) return vec4(0.0);
    vec3 pc = clamp(q, vec3(0.0), vec3(frame.volumeDims.xyz) - 1.0);
    uvec3 b0 = min(uvec3(pc) >> findLSB(frame.volumeDims.w), frame.pageDims.xyz - 1u);
    // A page entry of this level in slot 0: its cell at the atlas's origin.
    uint level = uint(dense.origin.w);
    BrickSlot bs = brickSlot((level << kPageLevelShift) | 1u, b0);
    SlotCell cell = cellAt(bs, pc);
    ivec3 i0 = cell.i0 + ivec3(bs.blB) - dense.origin.xyz - 1 + int(dense.sizes.y);
    return transfer(frame.decode.x + frame.decode.y * fetchTrilinear(denseData, i0, cell.t));
}
