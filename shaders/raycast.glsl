// The ray-cast template: one invocation per pixel marches the volume box in
// segments of frame.march.x world units, samples each segment at a per-pixel
// jittered position, skips bricks the transfer function makes invisible,
// shades the sample with the technique's shade() (included before this file)
// and composites front to back with the emission-absorption model of
// docs/rendering.md. The build wraps it per technique (raycast_<name>.comp).
layout(local_size_x = kWorkgroupSize, local_size_y = kWorkgroupSize, local_size_z = 1) in;

// A technique whose shade() costs more than a sample defines
// SVI_SHADE_SHOWN_ONLY (a constant expression, true where it does): its
// samples are then taken in a loop of their own up to the next one with
// opacity > 0 (the sample loop, below).
#ifdef SVI_SHADE_SHOWN_ONLY
const bool kShadeShownOnly = SVI_SHADE_SHOWN_ONLY;
#else
const bool kShadeShownOnly = false;
#endif

// Lavapipe ends every loop of an invocation once its SIMD row has run 65535
// loop iterations in all, silently (gallivm's LP_MAX_TGSI_LOOP_ITERATIONS,
// shared by every loop of the shader): a long ray (a small step, a long
// volume, a streaming pool's blend loops) came out cut short. So each ray
// counts its own iterations and pauses at frame.loops.x of them: it keeps
// where it is (its next segment here, T and C in the output), and the
// renderer dispatches the band again until no ray paused, each pass going
// on from the state the last one left, so a frame is the same bits in one
// pass or many. A row runs at most twice the iterations its lanes count
// (each loop's last, all-masked iteration uncounted), so eight lanes of at
// most 3500 each stay under the limit without a cross-lane count (exact
// counts with subgroupMax cost 5 % of an ea frame). frame.loops.x is
// 0xFFFFFFFF where there is no limit.
layout(std430, binding = 26) buffer RayStateBlock {
    uint pausedRays;  // rays of this pass that paused (the renderer clears it per pass)
    uint rayNext[];   // per pixel of the band: the next segment, or kRayDone
};
const uint kRayDone = 0xFFFFFFFFu;

void main() {
    // llvmpipe runs eight consecutive invocations of a row of the workgroup
    // as one SIMD vector, which waits for its slowest ray: each row's eight
    // are given a 4x2 block of pixels, whose rays stay closer together than
    // a row of 8 (8 % off ea and phong frames on lavapipe). A GPU's warp of
    // 32 gets an 8x4 block. (The map is for kWorkgroupSize 8.)
    uvec2 l = gl_LocalInvocationID.xy;
    uvec2 gid = gl_WorkGroupID.xy * kWorkgroupSize + uvec2((l.x & 3u) + 4u * (l.y & 1u), (l.x >> 2u) + 2u * (l.y >> 1u));
    uvec2 pix = gid + uvec2(0u, frame.tile.x);
    uint W = frame.image.x, H = frame.image.y;
    if (pix.x >= W || pix.y >= H || gid.y >= frame.tile.y) return;
    uint outIndex = gid.y * W + pix.x;
    // A later pass of the frame (frame.tile.z > 0) goes on where this ray paused.
    uint next = frame.tile.z == 0u ? 0u : rayNext[outIndex];
    if (next == kRayDone) return;

    vec3 o, d;
    cameraRay(pix, o, d);
    vec3 oIdx = indexPoint(o), dIdx = indexVector(d);
    float tNear, tFar;
    if (!intersectBox(oIdx, dIdx, tNear, tFar)) {
        outColor[outIndex] = vec4(0.0);
        outSamples[outIndex] = 0u;
        rayNext[outIndex] = kRayDone;
        return;
    }
    float len = tFar - tNear;
    float dt = frame.march.x;
    float j = jitter(pix.x, pix.y);
    float deltaRef = frame.march.w;
    uint segments = uint(ceil(len / dt));

    float T = 1.0;
    vec3 C = vec3(0.0);
    uint samples = 0u;
    if (frame.tile.z > 0u) {  // a paused ray: its output holds C and T itself, not 1 - T
        vec4 held = outColor[outIndex];
        C = held.rgb;
        T = held.a;
        samples = outSamples[outIndex];
    }
    // This ray's loop iterations in this pass: its own loops', and those of
    // the helpers it calls (loopCharge, common.glsl).
    uint loops = 16u;  // the set-up's
    uint loopLimit = frame.loops.x;
    bool paused = false;
    uint lastPage = 0xFFFFFFFFu;  // request once per brick entered, not per sample
    // Skips leave a box (a brick, a sub-block) at its exit: the ray's
    // reciprocal direction once per ray, not a division per axis and skip.
    vec3 invD = 1.0 / dIdx;
    bvec3 moving = greaterThan(abs(dIdx), vec3(1e-20)), upward = greaterThan(dIdx, vec3(0.0));
    float B = float(frame.volumeDims.w);
    // The sub-block edge S = B / kSubBlocks is a power of two: a shift, not
    // an integer division, which llvmpipe runs lane by lane (a division here
    // cost 13 % of an ea frame).
    uint subShift = findLSB(frame.volumeDims.w / kSubBlocks);
    uint k = next;
    for (; k < segments;) {
        // The sample loop (kShadeShownOnly): to the next sample with opacity
        // > 0. On llvmpipe every branch runs wherever one lane takes it, so
        // shading in the loop that takes the samples costs every sample
        // (phong's gradient, 24 fetches, at the 55 % of the engine's samples
        // with opacity 0); here lanes wait for each other at the shading,
        // which then serves every lane's sample that shows (phong 8 % faster;
        // ea, whose shading costs nothing, ran 55 % slower with it: its lanes
        // only waited).
        float seg, t;
        vec3 p, pc; uvec3 b0;
        uint e, pi;
        BrickSlot bs; SlotCell cell;
        vec4 rgba;
        bool found = false;
        while (k < segments) {
            // The skip loop: from segment k on to the first sample that may
            // show, leaving behind each box the transfer function makes
            // invisible. A skip in the loop that takes the samples cost a
            // whole sample (the eight fetches, the table, the compositing);
            // here lanes that have found their sample wait while the others
            // skip, and a skip costs one page and occupancy lookup (17 % off
            // an ea frame on the engine).
            while (k < segments) {
                // Charged for itself, the sample loop's iteration and the
                // outer one around it: every iteration of those two runs
                // one of this loop at least.
                loops += 3u + loopCharge;
                loopCharge = 0u;
                if (loops >= loopLimit) {
                    paused = true;
                    break;
                }
                float s0 = float(k) * dt;
                seg = min(dt, len - s0);
                if (seg <= 0.0) break;
                t = tNear + s0 + j * seg;
                p = oIdx + t * dIdx;
                e = pageEntry(p, pc, b0);
                pi = pageIndex(b0);
                bool resident = (e & kPageVisibleBit) != 0u && (e & kPageSlotMask) != 0u;
                bs = brickSlot(e, b0);
                cell = cellAt(bs, pc);
                // Inside a resident brick, a sub-block whose samples all have
                // opacity 0 (tested where no blend across levels reads past it).
                uvec3 sb = min(uvec3(cell.i0 - bs.origin) >> subShift, uvec3(kSubBlocks - 1u));
                bool show = resident && ((e & kPageBlendBit) != 0u || subBlockVisible(resident ? (e & kPageSlotMask) - 1u : 0u, sb));
                if (show) {
                    found = true;
                    break;
                }
                // A brick with nothing resident, invisible or visible with not
                // even a coarser stand-in (a store of one level has none; asked
                // for, skipped this frame), is left at its exit; an empty
                // sub-block at the point half a texel before its exit (the
                // exit's rounding cannot pass a sample of the next sub-block).
                // Both run wherever a lane takes either, so they share one exit.
                if ((e & kPageVisibleBit) != 0u && !resident) requests[pi] = 1u;
                vec3 lo, hi;
                if (resident) {
                    vec3 uLo = vec3(sb << subShift) + 0.5, uHi = vec3((sb + 1u) << subShift) - 0.5;
                    float sc = 1.0 / bs.invS;
                    lo = (uLo - 1.0 + bs.blB) * sc + bs.c;
                    hi = (uHi - 1.0 + bs.blB) * sc + bs.c;
                } else {
                    lo = mix(vec3(b0) * B, vec3(-0.5), equal(b0, uvec3(0u)));
                    hi = mix(vec3(b0) * B + B, vec3(frame.volumeDims.xyz) - 0.5, equal(b0, frame.pageDims.xyz - 1u));
                }
                vec3 tx = mix(vec3(3.0e38), (mix(lo, hi, upward) - p) * invD, moving);
                float tExit = t + max(min(tx.x, min(tx.y, tx.z)), 0.0);
                k = max(k + 1u, uint(max(floor((tExit - tNear) / dt), 0.0)));
            }
            if (paused || !found) break;
            if (pi != lastPage) {
                requests[pi] = 1u;
                lastPage = pi;
            }
            // A technique may keep the data beside its own values and define
            // SVI_CELL_VALUE to read them with one fetch (phong's voxel
            // gradients) or keep them for its shading (phong's stencil).
#ifdef SVI_CELL_VALUE
            float f = frame.decode.x + frame.decode.y * SVI_CELL_VALUE(cell, e, pc, b0);
#else
            float f = frame.decode.x + frame.decode.y * fetchTrilinear(atlas, cell.i0, cell.t);
#endif
            rgba = transfer(blendAcrossLevels(f, e, pc, b0));
            ++samples;
            if (!kShadeShownOnly || rgba.a > 0.0) break;
            found = false;
            ++k;
        }
        if (paused || !found) break;
        if (rgba.a > 0.0) {
            vec3 xw = o + t * d;
            float sigma = sigmaT(rgba.a, deltaRef);
            float a = 1.0 - exp(-sigma * seg);
            C += T * a * shade(rgba.rgb, xw, p, -d, cell);
            T *= 1.0 - a;
            if (T < frame.march.y) break;
        }
        ++k;
    }
    outSamples[outIndex] = samples;
    if (paused) {
        outColor[outIndex] = vec4(C, T);
        rayNext[outIndex] = k;
        atomicAdd(pausedRays, 1u);
    } else {
        outColor[outIndex] = vec4(C, 1.0 - T);
        rayNext[outIndex] = kRayDone;
    }
}
