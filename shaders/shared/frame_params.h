// Layouts shared by the ray-cast shader (GLSL 4.60) and the host (C++20).
// This one file compiles as both: the C++ side defines vec4/uvec4 with the
// 16-byte alignment std140/std430 give them, and every member is a vec4, a
// uvec4 or an array of them, so the C++ offsets equal the GLSL ones.
// tests/render/test_layout.cpp checks each offset against glslang's reflection
// of the compiled shader.
//
// Bindings of the ray-cast pipeline (set 0):
//   0  uniform  FrameParams (std140)
//   1  buffer   page table: one uint per level-0 brick, x fastest (encoding below)
//   2  sampler1D            transfer-function table: RGBA at kTfTableSize values
//                           evenly spaced from the first to the last control point
//   3  buffer   Light[]
//   4  buffer   vec4[]      output: premultiplied linear RGB, alpha = 1 - T; row 0 top
//   5  buffer   uint[]      samples taken per pixel
//   6  buffer   uint[]      requests: one uint per level-0 brick, x fastest; a ray
//                           sets it to 1 where it entered a visible brick (the host
//                           stamps the slot used and loads the target level where
//                           the entry's refine bit says it is not there yet)
//   7  buffer   vec4[]      probe.comp only: level-0 index positions to sample
//   8  sampler3D            the brick atlas: R8 or R16 UNORM, slots of (B+2)^3 voxels
//                           in a grid (streaming/brick_pool.h)
#ifndef SVI_SHADERS_SHARED_FRAME_PARAMS_H
#define SVI_SHADERS_SHARED_FRAME_PARAMS_H

#ifdef __cplusplus
#include <cstdint>
namespace svi::gpu {
using uint = uint32_t;
struct alignas(16) vec4 { float x = 0, y = 0, z = 0, w = 0; };
struct alignas(16) uvec4 { uint32_t x = 0, y = 0, z = 0, w = 0; };
#define SVI_CONST(type, name, value) constexpr type name = value
#else
#define SVI_CONST(type, name, value) const type name = value
#endif

// Entries of the transfer-function table. The table is exact at its entries
// and linear between them, so it equals the piecewise-linear function except
// in the cells that hold a control point; 4096 keeps that within 1/4096 of
// the table's value range (docs/rendering.md measures what it costs).
SVI_CONST(uint, kTfTableSize, 4096u);
// Levels the page table can point to (a 2^15 pyramid is far beyond any store).
SVI_CONST(uint, kMaxLevels, 16u);
SVI_CONST(uint, kWorkgroupSize, 8u);

// Page-table entry: bits 0..23 slot + 1 (0: not resident), 24..28 level of the
// brick in that slot, bit 29 blend (one of the 7 bricks at +x, +y, +z, their
// edges and the corner is visible and resident at another level: sampleVolume
// blends towards it in this brick's last voxel slab; without the bit it
// skips the neighbour reads), bit 30 refine (the slot holds a coarser level
// than the one selected for this brick: an ancestor standing in until the
// brick arrives), bit 31 visible (the transfer function gives some opacity
// to a value the brick or its apron holds). Not visible: the ray skips it.
SVI_CONST(uint, kPageSlotMask, 0x00FFFFFFu);
SVI_CONST(uint, kPageLevelShift, 24u);
SVI_CONST(uint, kPageLevelMask, 0x1Fu);
SVI_CONST(uint, kPageBlendBit, 0x20000000u);
SVI_CONST(uint, kPageRefineBit, 0x40000000u);
SVI_CONST(uint, kPageVisibleBit, 0x80000000u);

// Atlas voxel formats (atlasLayout.w).
SVI_CONST(uint, kAtlasU8, 0u);   // 4 voxels per uint, byte 0 first
SVI_CONST(uint, kAtlasU16, 1u);  // 2 voxels per uint, low half first

SVI_CONST(uint, kProjectionPerspective, 0u);
SVI_CONST(uint, kProjectionOrthographic, 1u);

struct FrameParams {
    vec4 eye;         // xyz: eye (perspective) or image-plane centre (ortho), world
    vec4 forward;     // xyz: unit view direction; w: projection
    vec4 right;       // xyz: right, scaled to half the image-plane width (at distance 1 or in world)
    vec4 up;          // xyz: up, scaled to half the image-plane height
    vec4 worldToIndex[3];     // row r: xyz row r of A^-1, w: row r of -A^-1 origin (world -> level-0 index;
                              // A = [axes[a] * spacing[a]]); the voxel cells are [-1/2, dims - 1/2] there
    vec4 gradientToWorld[3];  // row r: xyz row r of A^-T (index-space gradient -> world)
    vec4 indexToWorld[3];     // row r: xyz row r of A, w: origin[r] (level-0 index -> world)
    vec4 background;  // rgba the image is composited over (host side only for PNG)
    vec4 decode;      // x: offset, y: scale (value = x + y * fetched UNORM value in [0, 1]; the
                      // value is the data value over a power of two, Renderer::valueUnit_)
    vec4 tfMap;       // x: scale, y: offset (table coordinate = x * value + y)
    vec4 march;       // x: step (world), y: transmittance at which rays stop, z: gradient step (level-0 voxels),
                      // w: delta_ref (smallest spacing)
    vec4 material;    // phong: ka, kd, ks, shininess
    vec4 ambient;     // rgb: ambient light La
    vec4 medium;      // x: the Henyey-Greenstein g of pwi's phase (0: isotropic); y: pwi's in-scattering weight
    uvec4 image;      // x: width, y: height, z: tf points, w: lights
    uvec4 tile;       // x: first image row of this dispatch, y: its rows (a frame larger than one
                      // output binding renders in bands of rows; buffers 4 and 5 hold the band);
                      // z: this pass over the band, w: passes (Technique::framePasses; pass 0
                      // writes the output, later passes add to it; the ray caster's passes go
                      // on with the rays the one before paused, w unused)
    uvec4 volumeDims; // xyz: level-0 voxels; w: brick size B
    uvec4 pageDims;   // xyz: level-0 bricks
    uvec4 atlasLayout;// x: log2 grid x, y: log2 grid y (slots), z: slot edge B+2, w: format
    uvec4 loops;      // x: loop iterations a ray-cast row runs in one dispatch before it pauses
                      // (lavapipe's limit less a margin, Renderer::render; 0xFFFFFFFF: no limit)
    uvec4 levelDims[kMaxLevels];  // xyz: voxels of each level
};

struct Light {
    vec4 position;  // w = 0: xyz the direction light travels; w = 1: xyz a world position
    vec4 color;     // rgb: intensity L_l; w: an area light's spread (illumination::Light::spread)
};

#ifdef __cplusplus
}  // namespace svi::gpu
#endif
#endif
