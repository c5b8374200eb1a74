// Pieces of the ray caster that every technique shares: bindings, the jitter
// hash, the transfer function, volume sampling through the page table.
// On lavapipe every branch of a SIMD lane group runs with a mask (both sides
// of an if, every case of a switch), so what counts per sample is all the
// code on the path, taken or not: the atlas is read with texel fetches from
// one image (no switch over bindings) and the transfer function with one
// filtered lookup in its table.
// The brute-force reference (tests/reference/) implements the same model from
// docs/rendering.md independently.
#extension GL_GOOGLE_include_directive : require
// [[dont_unroll]] keeps the blend neighbours and 6 gradient samples as loops:
// unrolled, lavapipe spends seconds compiling the phong pipeline.
#extension GL_EXT_control_flow_attributes : require
#extension GL_KHR_shader_subgroup_vote : require
#include "shared/frame_params.h"

layout(std140, binding = 0) uniform FrameBlock { FrameParams frame; };
layout(std430, binding = 1) readonly buffer PageTable { uint page[]; };
layout(binding = 2) uniform sampler1D tfTable;
layout(std430, binding = 3) readonly buffer LightBlock { Light lights[]; };
// Read-write: a frame of several passes (FrameParams::tile.z, .w) adds to them.
layout(std430, binding = 4) buffer OutBlock { vec4 outColor[]; };
layout(std430, binding = 5) buffer SampleBlock { uint outSamples[]; };
layout(std430, binding = 6) writeonly buffer RequestBlock { uint requests[]; };

// Per slot, which of its kSubBlocks^3 sub-blocks the transfer function may
// show: bit x + N y + N^2 z of the slot's kSubBlocks^3 / 32 words
// (render/device_pool.cpp, markOccupancy, with the same N).
const uint kSubBlocks = 4u;
layout(std430, binding = 7) readonly buffer OccupancyBlock { uint occupancy[]; };
bool subBlockVisible(uint slot, uvec3 sb) {
    uint bit = sb.x + kSubBlocks * (sb.y + kSubBlocks * sb.z);
    return ((occupancy[slot * ((kSubBlocks * kSubBlocks * kSubBlocks + 31u) / 32u) + (bit >> 5u)] >> (bit & 31u)) & 1u) != 0u;
}
layout(binding = 8) uniform sampler3D atlas;

// Loop iterations the helpers below have run since the ray caster last took
// them into its count (lavapipe's loop limit: shaders/raycast.glsl,
// RayStateBlock). Every loop a frame's code runs per sample adds its trip
// count here.
uint loopCharge = 0u;

// A 32-bit integer hash: one PCG step and its output permutation.
uint pcgHash(uint v) {
    v = v * 747796405u + 2891336453u;
    uint w = ((v >> ((v >> 28u) + 4u)) ^ v) * 277803737u;
    return (w >> 22u) ^ w;
}

// Per-pixel start offset in [0,1) from pcgHash, so images are reproducible
// and the CPU reference gets the same offsets bit for bit.
float jitter(uint x, uint y) { return float(pcgHash(x * 1973u + y * 9277u + 26699u) >> 8u) * (1.0 / 16777216.0); }

// alpha = 1 would make sigma_t infinite; clamped here and in the CPU reference.
const float kAlphaMax = 0.999999;

// Extinction (world units^-1) of opacity alpha per delta_ref (docs/rendering.md).
float sigmaT(float alpha, float deltaRef) { return -log(1.0 - min(alpha, kAlphaMax)) / deltaRef; }

// Piecewise-linear transfer function, read from its table (frame_params.h:
// kTfTableSize); clamps outside the first/last point.
vec4 transfer(float f) {
    return textureLod(tfTable, f * frame.tfMap.x + frame.tfMap.y, 0.0);
}

// The camera ray through the centre of pixel pix (docs/rendering.md, "Camera"), world.
void cameraRay(uvec2 pix, out vec3 o, out vec3 d) {
    float sx = 2.0 * (float(pix.x) + 0.5) / float(frame.image.x) - 1.0;
    float sy = 1.0 - 2.0 * (float(pix.y) + 0.5) / float(frame.image.y);
    if (floatBitsToUint(frame.forward.w) == kProjectionOrthographic) {
        o = frame.eye.xyz + sx * frame.right.xyz + sy * frame.up.xyz;
        d = frame.forward.xyz;
    } else {
        o = frame.eye.xyz;
        d = normalize(frame.forward.xyz + sx * frame.right.xyz + sy * frame.up.xyz);
    }
}

// Into level-0 index space (the map is affine, so a ray stays a line there;
// its t keeps measuring world distance, so steps, sigma_t and delta_ref keep
// their meaning).
vec3 indexVector(vec3 w) {
    return vec3(dot(frame.worldToIndex[0].xyz, w), dot(frame.worldToIndex[1].xyz, w), dot(frame.worldToIndex[2].xyz, w));
}
vec3 indexPoint(vec3 w) {
    return indexVector(w) + vec3(frame.worldToIndex[0].w, frame.worldToIndex[1].w, frame.worldToIndex[2].w);
}

// Ray o + t d (level-0 index space, t in world distance) against the voxel
// cells [-1/2, dims - 1/2]: in world a parallelepiped, in index space a box.
// False on a miss. Rays parallel to a face are handled without dividing by
// zero (no NaN from 0 * inf).
bool intersectBox(vec3 o, vec3 d, out float t0, out float t1) {
    t0 = 0.0;
    t1 = 3.0e38;
    vec3 dims = vec3(frame.volumeDims.xyz);
    for (int a = 0; a < 3; ++a) {
        float lo = -0.5, hi = dims[a] - 0.5;
        if (abs(d[a]) < 1e-20) {
            if (o[a] < lo || o[a] > hi) return false;
            continue;
        }
        float ta = (lo - o[a]) / d[a], tb = (hi - o[a]) / d[a];
        t0 = max(t0, min(ta, tb));
        t1 = min(t1, max(ta, tb));
    }
    return t0 < t1;
}

// Specialisation constant 0: whether sampleVolume blends across levels.
layout(constant_id = 0) const bool kInterblockBlend = true;

uint pageIndex(uvec3 b0) { return b0.x + frame.pageDims.x * (b0.y + frame.pageDims.y * b0.z); }

// Page-table entry of the level-0 brick holding index position p (clamped).
// The brick size is a power of two (8, 16, 32 or 64), so a shift finds the
// brick: an integer division has no vector instruction on a CPU, and
// llvmpipe runs it lane by lane.
uint pageEntry(vec3 p, out vec3 pc, out uvec3 b0) {
    vec3 hi = vec3(frame.volumeDims.xyz) - 1.0;
    pc = clamp(p, vec3(0.0), hi);
    b0 = min(uvec3(pc) >> findLSB(frame.volumeDims.w), frame.pageDims.xyz - 1u);
    return page[pageIndex(b0)];
}

// A resident brick's slot, resolved from its page entry (the ray caster does
// so per sample: a loop over each brick's samples measured 23 % slower on
// lavapipe, docs/rendering.md "Performance"). A level-0 index position p,
// clamped to the volume, maps to slot coordinates u = ((p - c) / s - bl B) + 1
// (s = 2^level, c = (s - 1) / 2, bl the brick at its level, the apron at
// u = 0). The slot repeats the level's border voxel beyond the volume's and
// the level's borders (streaming/brick_assembler.h), so reading past them
// gives what clamping the level position would: u is only kept inside the
// slot, and no per-level bounds are looked up (an array indexed per lane is a
// gather on llvmpipe, and the clamps cost 10 % of an ea frame).
struct BrickSlot {
    vec3 blB;       // bl * B
    float c, invS;  // (s - 1) / 2 and 1 / s (exact: s is a power of two)
    ivec3 origin;   // texel of the slot's apron corner in the atlas
    ivec3 cell;     // the slot's cell in the slot grid (origin = cell * slot edge)
};

// Slot `slot`'s cell in the atlas's slot grid (its apron corner is the cell
// times the slot edge): the slot index's bit fields (streaming/brick_pool.h).
ivec3 slotGridCell(uint slot) {
    return ivec3(slot & ((1u << frame.atlasLayout.x) - 1u), (slot >> frame.atlasLayout.x) & ((1u << frame.atlasLayout.y) - 1u),
                 slot >> (frame.atlasLayout.x + frame.atlasLayout.y));
}

BrickSlot brickSlot(uint entry, uvec3 b0) {
    BrickSlot bs;
    uint slot = (entry & kPageSlotMask) - 1u;
    uint level = (entry >> kPageLevelShift) & kPageLevelMask;
    float s = float(1u << level);
    bs.c = 0.5 * (s - 1.0);
    bs.invS = 1.0 / s;
    bs.blB = vec3((b0 >> level) * frame.volumeDims.w);
    bs.cell = slotGridCell(slot);
    bs.origin = bs.cell * int(frame.atlasLayout.z);
    return bs;
}

// The trilinear cell of level-0 index position p in a resolved slot: the
// texel i0 at its low corner and the weights t. Every image that shares the
// atlas's slot grid (the volume, a technique's cache) is read through it.
struct SlotCell {
    ivec3 i0;
    vec3 t;
    ivec3 slot;  // the slot's grid cell: where a coarser cache on the same grid finds its texels (sh)
};

SlotCell cellAt(BrickSlot bs, vec3 p) {
    float edge = float(frame.atlasLayout.z);
    vec3 u = clamp(((p - bs.c) * bs.invS - bs.blB) + 1.0, vec3(0.0), vec3(edge - 1.0));
    vec3 fl = min(floor(u), vec3(edge - 2.0));
    SlotCell cell;
    cell.t = u - fl;
    cell.i0 = bs.origin + ivec3(fl);
    cell.slot = bs.cell;
    return cell;
}

// The same for one position, with the brick looked up (entry e, resident).
void slotCell(uint entry, vec3 pc, uvec3 b0, out ivec3 i0, out vec3 t) {
    SlotCell cell = cellAt(brickSlot(entry, b0), pc);
    i0 = cell.i0;
    t = cell.t;
}

// The cell of a cache on a coarser texel grid of the same slots (sh, lao
// with --ao-spacing): s slot voxels per texel, E = B / s + 2 texels per
// slot edge. Slot coordinate u (apron at 0) maps to texel coordinate
// c = (u - 1 - (s - 1)/2) / s + 1, texel j sitting at the centre of the s^3
// slot voxels from 1 + s (j - 1). At s = 1 it is the atlas cell itself.
SlotCell latticeCell(SlotCell cell, float s, int E) {
    vec3 u = vec3(cell.i0 - cell.slot * int(frame.atlasLayout.z)) + cell.t;
    vec3 c = (u - 1.0 - 0.5 * (s - 1.0)) / s + 1.0;
    vec3 fl = clamp(floor(c), vec3(0.0), vec3(float(E - 2)));
    SlotCell r;
    r.t = clamp(c - fl, 0.0, 1.0);
    r.i0 = cell.slot * E + ivec3(fl);
    r.slot = cell.slot;
    return r;
}

// A trilinear cell's eight texels: lo = c000, c100, c010, c110 and
// hi = c001, c101, c011, c111 (cxyz the texel at i0 + (x, y, z)).
struct CellTexels {
    vec4 lo, hi;
};

CellTexels fetchCell(sampler3D img, ivec3 i0) {
    CellTexels c;
    c.lo = vec4(texelFetch(img, i0, 0).r, texelFetch(img, i0 + ivec3(1, 0, 0), 0).r, texelFetch(img, i0 + ivec3(0, 1, 0), 0).r,
                texelFetch(img, i0 + ivec3(1, 1, 0), 0).r);
    c.hi = vec4(texelFetch(img, i0 + ivec3(0, 0, 1), 0).r, texelFetch(img, i0 + ivec3(1, 0, 1), 0).r,
                texelFetch(img, i0 + ivec3(0, 1, 1), 0).r, texelFetch(img, i0 + ivec3(1, 1, 1), 0).r);
    return c;
}

// Every trilinear sample of one channel goes through this one expression, so
// a value computed from any texels in any order of fetching is the same bits.
float trilinear(CellTexels c, vec3 t) {
    return mix(mix(mix(c.lo.x, c.lo.y, t.x), mix(c.lo.z, c.lo.w, t.x), t.y), mix(mix(c.hi.x, c.hi.y, t.x), mix(c.hi.z, c.hi.w, t.x), t.y), t.z);
}

// Trilinear by hand from eight texel fetches at integer coordinates, not
// the sampler's filter: the weights then do not depend on where in the
// atlas the slot sits, so a brick samples bit for bit the same in any slot
// (streamed equals resident, bricked equals dense), and on lavapipe it costs
// the same as textureLod (measured; llvmpipe's 8-bit filter path would also
// round u8 results to whole codes).
float fetchTrilinear(sampler3D img, ivec3 i0, vec3 t) { return trilinear(fetchCell(img, i0), t); }

// The same for four channels (sh's coefficients, pwi's light with in-scattering).
vec4 fetchTrilinear4(sampler3D img, ivec3 i0, vec3 t) {
    vec4 c000 = texelFetch(img, i0, 0), c100 = texelFetch(img, i0 + ivec3(1,0,0), 0);
    vec4 c010 = texelFetch(img, i0 + ivec3(0,1,0), 0), c110 = texelFetch(img, i0 + ivec3(1,1,0), 0);
    vec4 c001 = texelFetch(img, i0 + ivec3(0,0,1), 0), c101 = texelFetch(img, i0 + ivec3(1,0,1), 0);
    vec4 c011 = texelFetch(img, i0 + ivec3(0,1,1), 0), c111 = texelFetch(img, i0 + ivec3(1,1,1), 0);
    return mix(mix(mix(c000, c100, t.x), mix(c010, c110, t.x), t.y), mix(mix(c001, c101, t.x), mix(c011, c111, t.x), t.y), t.z);
}

// Data value at level-0 index position p; valid only where the entry is resident.
float sampleResident(uint entry, vec3 pc, uvec3 b0) {
    ivec3 i0; vec3 t;
    slotCell(entry, pc, b0, i0, t);
    return frame.decode.x + frame.decode.y * fetchTrilinear(atlas, i0, t);
}

// The field the volume shows at pc inside level-0 brick b0 (entry e, visible
// and resident). Inside a brick it is the resident slot's trilinear sample.
// Bricks of one level agree at their faces through the aprons; where a
// neighbour renders from another level (the level-of-detail selection, or an
// ancestor standing in) the two fields differ, and a plain lookup would show
// a seam. So in the last level-0 voxel before each +x/+y/+z face the value
// blends linearly towards the neighbours' own samples, reaching theirs at the
// face: the field is continuous (C0) across any mix of levels. This is
// interblock interpolation after Ljung et al. (2006) with a transition one
// level-0 voxel wide, the widest that every slot's 1-voxel apron can serve
// (a level-l slot reaches (2^l + 1)/2 voxels below its brick). Up to 8
// bricks take part at a corner; weights are trilinear and renormalised over
// the visible ones. Neighbours of the same level hold the same field there
// and cost no fetch; where all of them do, the entry's blend bit is clear and
// the value is exactly the slot's sample (one level everywhere: no cost).
// v is the resident slot's own sample at pc, which the ray caster has
// already fetched and passes in (w is clamped so that a position past the
// face by rounding cannot weigh beyond the neighbour).
float blendAcrossLevels(float v, uint e, vec3 pc, uvec3 b0) {
    // Decided per subgroup (lanes without the bit that go on find no
    // neighbour of another level and return v unchanged). Even so, on
    // lavapipe the code's presence costs 17% of an ea frame and 27% of a
    // phong one, so resident pools without blend bits build their pipelines
    // with kInterblockBlend false and the compiler drops it.
    if (!kInterblockBlend || !subgroupAny((e & kPageBlendBit) != 0u)) return v;
    float B = float(frame.volumeDims.w);
    uvec3 zone = uvec3(greaterThan(pc, vec3(b0) * B + (B - 1.0))) & uvec3(lessThan(b0 + 1u, frame.pageDims.xyz));
    if (zone == uvec3(0u)) return v;
    vec3 w = min(pc - (vec3(b0) * B + (B - 1.0)), 1.0) * vec3(zone);  // weight of the +side per axis
    uint level = (e >> kPageLevelShift) & kPageLevelMask;
    float own = (1.0 - w.x) * (1.0 - w.y) * (1.0 - w.z);
    float sum = 0.0, wsum = own;
    loopCharge += 7u;
    [[dont_unroll]] for (uint c = 1u; c < 8u; ++c) {
        uvec3 d = uvec3(c & 1u, (c >> 1u) & 1u, c >> 2u);
        if (any(greaterThan(d, zone))) continue;
        uvec3 bn = b0 + d;
        uint en = page[pageIndex(bn)];
        if ((en & kPageVisibleBit) == 0u || (en & kPageSlotMask) == 0u) continue;
        // The neighbour's brick serves this sample: stamp it used, and ask
        // for its selected level where an ancestor stands in.
        requests[pageIndex(bn)] = 1u;
        vec3 wd = mix(1.0 - w, w, vec3(d));
        float wc = wd.x * wd.y * wd.z;
        wsum += wc;
        if (((en >> kPageLevelShift) & kPageLevelMask) != level) sum += wc * (sampleResident(en, pc, bn) - v);
    }
    return v + sum / wsum;
}

float sampleVolume(uint e, vec3 pc, uvec3 b0) { return blendAcrossLevels(sampleResident(e, pc, b0), e, pc, b0); }

// Colour and opacity c, alpha of f(p); 0 in bricks the transfer function makes invisible.
vec4 rgbaAt(vec3 p) {
    vec3 pc; uvec3 b0;
    uint e = pageEntry(p, pc, b0);
    if ((e & kPageVisibleBit) == 0u || (e & kPageSlotMask) == 0u) return vec4(0.0);
    // Gradient samples may reach bricks the ray itself never enters: ask for
    // those too, or the converged image would keep a coarse stand-in there.
    if ((e & kPageRefineBit) != 0u) requests[pageIndex(b0)] = 1u;
    return transfer(sampleVolume(e, pc, b0));
}

float opacityAt(vec3 p) { return rgbaAt(p).a; }

// Index-space central differences of alpha(f) over h level-0 voxels,
// alpha(p + h e_a) - alpha(p - h e_a) per axis a: the numerator of the
// gradient, each in [-1, 1] (phong's gradient cache keeps these as 16-bit
// codes: shaders/gradient_update.comp).
vec3 opacityDifferences(vec3 p) {
    float h = frame.march.z;
    vec3 g = vec3(0.0);
    loopCharge += 6u;
    // The same sum as the CPU reference.
    [[dont_unroll]] for (int i = 0; i < 6; ++i) {
        int axis = i >> 1;
        float sgn = (i & 1) == 0 ? 1.0 : -1.0;
        vec3 offset = vec3(0.0);
        offset[axis] = sgn * h;
        g[axis] += sgn * opacityAt(p + offset);
    }
    return g;
}

// opacityDifferences for a sample whose cell is resolved: entry e of level-0
// brick b0, its cell and the cell's eight texels c already fetched. h is one
// voxel of the pool's level, so where the sample's slot is of that level
// each of the six positions p +- h e_a has the sample's weights t and its
// cell shifted by one texel: the six cells cover 32 texels, 8 of them c,
// 24 fetched here (6 x 8 through the page table before; per-sample phong
// frames 35 % faster on lavapipe). The apron holds one layer, so where the
// cell is the slot's last (or, above level 0, its first) the texels past it
// come from the neighbouring slot of the same level (faceBases), and where
// there is none they repeat the apron: the volume's border repeats its
// voxels, and next to a brick the transfer function makes invisible the
// values are of its neighbourhood, whose opacity is 0 as opacityAt's answer
// there (stencilOpacity). A pool that blends across levels
// (kInterblockBlend) gives each position what opacityAt does: the
// neighbouring brick's own sample where it is of another level, blended. So
// a converged stream, one level everywhere, has the resident pool's bits.
vec4 faceTexels(ivec3 base, ivec3 u, ivec3 v) {
    return vec4(texelFetch(atlas, base, 0).r, texelFetch(atlas, base + u, 0).r, texelFetch(atlas, base + v, 0).r,
                texelFetch(atlas, base + u + v, 0).r);
}

// Opacity at position q of the shifted cell's value v (level-0 index
// space); `shifted`: v holds there (the sample's slot is of the pool's
// level). Where q's brick is one the transfer function makes invisible, v
// is a value of that brick's neighbourhood and its opacity 0 as opacityAt's
// (which does not look the data up there); the resident pool does not look
// q up, and a streaming one reads v there too, so both give the same bits.
float stencilOpacity(float v, bool shifted, vec3 q) {
    float f = frame.decode.x + frame.decode.y * v;
    if (kInterblockBlend) {
        // As opacityAt: the neighbouring brick's own sample where it is of
        // another level, blended, and asked for where a coarser stand-in
        // holds it.
        vec3 pc; uvec3 bn;
        uint en = pageEntry(q, pc, bn);
        if ((en & kPageVisibleBit) != 0u && (en & kPageSlotMask) != 0u) {
            if ((en & kPageRefineBit) != 0u) requests[pageIndex(bn)] = 1u;
            if (!shifted || ((en >> kPageLevelShift) & kPageLevelMask) != uint(findLSB(uint(frame.march.z)))) f = sampleResident(en, pc, bn);
            f = blendAcrossLevels(f, en, pc, bn);
        }
    }
    return transfer(f).a;
}

// The base texels of the faces the cell shifted by one texel along axis a
// adds, below (lo) and above (hi): in the slot where it holds the texel (its
// apron one layer), else in the neighbouring brick's slot of the same level
// (the cell is the slot's last, or at a level above 0 its first, between the
// apron and the first voxel: never both, so one page lookup per axis), else
// the slot's own apron repeated.
void faceBases(SlotCell cell, uint level, uvec3 b0, int a, out ivec3 lo, out ivec3 hi) {
    int B = int(frame.volumeDims.w);
    ivec3 ea = ivec3(0);
    ea[a] = 1;
    ivec3 local = cell.i0 - cell.slot * int(frame.atlasLayout.z);
    int dir = local[a] == 0 ? -1 : 1;  // the side that may need the neighbour
    uvec3 bn = uvec3(ivec3(b0) + dir * ea);
    bool inside = dir > 0 ? bn[a] < frame.pageDims[a] : b0[a] > 0u;
    uint en = inside ? page[pageIndex(bn)] : 0u;
    bool same = (en & kPageSlotMask) != 0u && ((en >> kPageLevelShift) & kPageLevelMask) == level;
    // Slot texel k of one brick is texel k -+ B of the next along +-a.
    ivec3 there = slotGridCell((en & kPageSlotMask) - 1u) * int(frame.atlasLayout.z) + local - dir * B * ea;
    lo = local[a] > 0 ? cell.i0 - ea : same ? there - ea : cell.i0;
    hi = local[a] < B ? cell.i0 + 2 * ea : same ? there + 2 * ea : cell.i0 + ea;
}

vec3 stencilDifferences(vec3 pc, uint e, uvec3 b0, SlotCell cell, CellTexels c) {
    float h = frame.march.z;
    vec3 t = cell.t;
    uint level = (e >> kPageLevelShift) & kPageLevelMask;
    // Only a pool with the blend code maps slots of other levels
    // (render/renderer.cpp): there the shifted cells are not the
    // positions', replaced in stencilOpacity.
    bool shifted = level == uint(findLSB(uint(h)));
    ivec3 X = ivec3(1, 0, 0), Y = ivec3(0, 1, 0), Z = ivec3(0, 0, 1);
    ivec3 lo, hi;
    faceBases(cell, level, b0, 0, lo, hi);
    vec4 px = faceTexels(hi, Y, Z), mx = faceTexels(lo, Y, Z);
    faceBases(cell, level, b0, 1, lo, hi);
    vec4 py = faceTexels(hi, X, Z), my = faceTexels(lo, X, Z);
    faceBases(cell, level, b0, 2, lo, hi);
    vec4 pz = faceTexels(hi, X, Y), mz = faceTexels(lo, X, Y);
    // The shifted cells' texels in CellTexels order (face texel k: first
    // other axis k & 1, second k >> 1).
    CellTexels cpx = CellTexels(vec4(c.lo.y, px.x, c.lo.w, px.y), vec4(c.hi.y, px.z, c.hi.w, px.w));
    CellTexels cmx = CellTexels(vec4(mx.x, c.lo.x, mx.y, c.lo.z), vec4(mx.z, c.hi.x, mx.w, c.hi.z));
    CellTexels cpy = CellTexels(vec4(c.lo.z, c.lo.w, py.x, py.y), vec4(c.hi.z, c.hi.w, py.z, py.w));
    CellTexels cmy = CellTexels(vec4(my.x, my.y, c.lo.x, c.lo.y), vec4(my.z, my.w, c.hi.x, c.hi.y));
    CellTexels cpz = CellTexels(c.hi, pz);
    CellTexels cmz = CellTexels(mz, c.lo);
    // The same sum as opacityDifferences.
    vec3 g = vec3(0.0);
    g.x += stencilOpacity(trilinear(cpx, t), shifted, pc + vec3(h, 0.0, 0.0));
    g.x += -stencilOpacity(trilinear(cmx, t), shifted, pc - vec3(h, 0.0, 0.0));
    g.y += stencilOpacity(trilinear(cpy, t), shifted, pc + vec3(0.0, h, 0.0));
    g.y += -stencilOpacity(trilinear(cmy, t), shifted, pc - vec3(0.0, h, 0.0));
    g.z += stencilOpacity(trilinear(cpz, t), shifted, pc + vec3(0.0, 0.0, h));
    g.z += -stencilOpacity(trilinear(cmz, t), shifted, pc - vec3(0.0, 0.0, h));
    return g;
}

// The world-space gradient of central differences d: d / 2h in index space
// mapped by A^-T (chain rule: the gradient is a covector), which for
// axis-aligned volumes is the old division by spacing.
vec3 worldGradient(vec3 d) {
    vec3 g = d / (2.0 * frame.march.z);
    return vec3(dot(frame.gradientToWorld[0].xyz, g), dot(frame.gradientToWorld[1].xyz, g),
                dot(frame.gradientToWorld[2].xyz, g));
}

// World-space gradient of alpha(f) by central differences at p.
vec3 opacityGradient(vec3 p) { return worldGradient(opacityDifferences(p)); }

// The gradient lights of phong and lao (docs/rendering.md, "phong"): the sum
// over the frame's lights of Ll (kd max(n.wi, 0) + ks max(n.h, 0)^shininess),
// n = -g / |g| for the opacity gradient g, h the normalised half vector of
// wi and wo. Where |g| * delta_ref is below kMinGradient the sample has no
// normal and the lights add nothing.
const float kMinGradient = 1e-4;

vec3 lightsOnGradient(vec3 g, vec3 xWorld, vec3 toEye) {
    vec3 radiance = vec3(0.0);
    float gl = length(g);
    if (!(gl * frame.march.w > kMinGradient)) return radiance;
    vec3 n = -g / gl;
    loopCharge += frame.image.w;
    for (uint i = 0u; i < frame.image.w; ++i) {
        vec3 wi;
        if (lights[i].position.w == 0.0) {
            wi = -lights[i].position.xyz;  // host normalises directions
        } else {
            vec3 toLight = lights[i].position.xyz - xWorld;
            float dist = length(toLight);
            if (dist < 1e-6) continue;  // light at the sample: no direction
            wi = toLight / dist;
        }
        float diffuse = frame.material.y * max(dot(n, wi), 0.0);
        vec3 h = wi + toEye;
        float hl = length(h);
        float specular = hl > 1e-6 ? frame.material.z * pow(max(dot(n, h / hl), 0.0), frame.material.w) : 0.0;
        radiance += lights[i].color.rgb * (diffuse + specular);
    }
    return radiance;
}

// The same with the gradient by central differences at the sample, clamped
// to the box of the voxel centres as phong's is (stencilDifferences);
// without lights the six gradient samples are not taken.
vec3 gradientLights(vec3 pIndex, vec3 xWorld, vec3 toEye) {
    if (frame.image.w == 0u) return vec3(0.0);
    return lightsOnGradient(opacityGradient(clamp(pIndex, vec3(0.0), vec3(frame.volumeDims.xyz) - 1.0)), xWorld, toEye);
}

// Texel `lin` of an E^3 block (x fastest) as its coordinates. An integer
// division has no vector instruction on a CPU and llvmpipe runs it lane by
// lane (with texelRead's shifts, phong's gradient pass on the engine went
// from 0.76 to 0.71 s); the quotients here come from float products, exact
// for lin < 2^20 (the margin to the next integer, 0.5 / E, is more than the
// rounding): every slot and cache block has fewer texels.
uvec3 blockTexel(uint lin, uint E) {
    float inv = 1.0 / float(E);
    uint q = uint((float(lin) + 0.5) * inv);  // lin / E
    uint z = uint((float(q) + 0.5) * inv);    // lin / E^2
    return uvec3(lin - q * E, q - z * E, z);
}

// The per-voxel offset j of a pass's ray segments (docs/rendering.md, "lao").
float voxelJitter(ivec3 v, uint m) { return jitter(uint(v.x) + 7919u * uint(v.z), uint(v.y) + 104729u * m); }

// Level-0 index position inside the volume's voxel cells.
bool insideVolume(vec3 q) {
    return all(greaterThanEqual(q, vec3(-0.5))) && all(lessThanEqual(q, vec3(frame.volumeDims.xyz) - 0.5));
}

// The world length of a level-0 index displacement d: |A d|.
float worldLength(vec3 d) {
    return length(vec3(dot(frame.indexToWorld[0].xyz, d), dot(frame.indexToWorld[1].xyz, d),
                       dot(frame.indexToWorld[2].xyz, d)));
}

// Opacity (colour and opacity) with the medium empty outside the volume box
// (rays of the update passes).
float opacityInside(vec3 q) { return insideVolume(q) ? opacityAt(q) : 0.0; }
vec4 rgbaInside(vec3 q) { return insideVolume(q) ? rgbaAt(q) : vec4(0.0); }
