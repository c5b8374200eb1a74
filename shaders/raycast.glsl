// The ray-cast template: one invocation per pixel marches the volume box in
// segments of frame.march.x world units, samples each segment at a per-pixel
// jittered position, skips bricks the transfer function makes invisible,
// shades the sample with the technique's shade() (included before this file)
// and composites front to back with the emission-absorption model of
// docs/rendering.md. The build wraps it per technique (raycast_<name>.comp).
layout(local_size_x = kWorkgroupSize, local_size_y = kWorkgroupSize, local_size_z = 1) in;

// Ray parameter where the ray leaves the level-0 brick b0 (index space).
float brickExit(vec3 p, vec3 dIdx, uvec3 b0) {
    float B = float(frame.volumeDims.w);
    vec3 lo = vec3(b0) * B, hi = lo + B;
    vec3 dims = vec3(frame.volumeDims.xyz);
    float t = 3.0e38;
    for (int a = 0; a < 3; ++a) {
        if (b0[a] == 0u) lo[a] = -0.5;
        if (b0[a] == frame.pageDims[a] - 1u) hi[a] = dims[a] - 0.5;
        if (dIdx[a] > 1e-20) t = min(t, (hi[a] - p[a]) / dIdx[a]);
        else if (dIdx[a] < -1e-20) t = min(t, (lo[a] - p[a]) / dIdx[a]);
    }
    return max(t, 0.0);
}

void main() {
    uvec2 pix = gl_GlobalInvocationID.xy + uvec2(0u, frame.tile.x);
    uint W = frame.image.x, H = frame.image.y;
    if (pix.x >= W || pix.y >= H || gl_GlobalInvocationID.y >= frame.tile.y) return;
    uint outIndex = gl_GlobalInvocationID.y * W + pix.x;

    vec3 o, d;
    cameraRay(pix, o, d);
    vec3 oIdx = indexPoint(o), dIdx = indexVector(d);
    float tNear, tFar;
    if (!intersectBox(oIdx, dIdx, tNear, tFar)) {
        outColor[outIndex] = vec4(0.0);
        outSamples[outIndex] = 0u;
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
    uint lastPage = 0xFFFFFFFFu;  // request once per brick entered, not per sample
    for (uint k = 0u; k < segments;) {
        float s0 = float(k) * dt;
        float seg = min(dt, len - s0);
        if (seg <= 0.0) break;
        float t = tNear + s0 + j * seg;
        vec3 xw = o + t * d;
        vec3 p = oIdx + t * dIdx;
        vec3 pc; uvec3 b0;
        uint e = pageEntry(p, pc, b0);
        if ((e & kPageVisibleBit) == 0u || (e & kPageSlotMask) == 0u) {
            // A visible brick with nothing resident, not even a coarser
            // stand-in (a store of one level has none): ask for it, and
            // skip it this frame.
            if ((e & kPageVisibleBit) != 0u) requests[pageIndex(b0)] = 1u;
            // Empty-space skip: resume at the segment holding the brick exit.
            float tExit = t + brickExit(p, dIdx, b0);
            uint next = uint(max(floor((tExit - tNear) / dt), 0.0));
            k = max(k + 1u, next);
            continue;
        }
        uint pi = pageIndex(b0);
        if (pi != lastPage) {
            requests[pi] = 1u;
            lastPage = pi;
        }
        BrickSlot bs = brickSlot(e, b0);
        SlotCell cell = cellAt(bs, pc);
        if ((e & kPageBlendBit) == 0u) {
            // Empty-space skip inside the brick: a sub-block whose samples
            // all have opacity 0. Resume at the segment holding the point
            // half a texel before its exit (the exit's rounding cannot pass
            // a sample of the next sub-block).
            uint S = frame.volumeDims.w / kSubBlocks;
            uvec3 sb = min(uvec3(cell.i0 - bs.origin) / S, uvec3(kSubBlocks - 1u));
            if (!subBlockVisible((e & kPageSlotMask) - 1u, sb)) {
                vec3 uLo = vec3(sb * S) + 0.5, uHi = vec3((sb + 1u) * S) - 0.5;
                float s = 1.0 / bs.invS;
                vec3 pLo = (uLo - 1.0 + bs.blB) * s + bs.c, pHi = (uHi - 1.0 + bs.blB) * s + bs.c;
                float tx = 3.0e38;
                for (int a = 0; a < 3; ++a) {
                    if (dIdx[a] > 1e-20) tx = min(tx, (pHi[a] - p[a]) / dIdx[a]);
                    else if (dIdx[a] < -1e-20) tx = min(tx, (pLo[a] - p[a]) / dIdx[a]);
                }
                uint next = uint(max(floor((t + max(tx, 0.0) - tNear) / dt), 0.0));
                k = max(k + 1u, next);
                continue;
            }
        }
        // A technique may keep the data beside its own values and define
        // SVI_CELL_VALUE to read them with one fetch (phong's voxel gradients).
#ifdef SVI_CELL_VALUE
        float f = frame.decode.x + frame.decode.y * SVI_CELL_VALUE(cell);
#else
        float f = frame.decode.x + frame.decode.y * fetchTrilinear(atlas, cell.i0, cell.t);
#endif
        vec4 rgba = transfer(blendAcrossLevels(f, e, pc, b0));
        ++samples;
        if (rgba.a > 0.0) {
            float sigma = sigmaT(rgba.a, deltaRef);
            float a = 1.0 - exp(-sigma * seg);
            C += T * a * shade(rgba.rgb, xw, p, -d, cell);
            T *= 1.0 - a;
            if (T < frame.march.y) break;
        }
        ++k;
    }
    outColor[outIndex] = vec4(C, 1.0 - T);
    outSamples[outIndex] = samples;
}
