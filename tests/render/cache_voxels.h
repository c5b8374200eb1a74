// A technique's cache checked voxel by voxel: every `stride`-th voxel (x
// fastest, apron included) of every resident slot against an expected
// value at the same point, and what a progressive cache must show. Shared by
// the lao, pwi and sh tests.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <glm/vec3.hpp>

#include "render/renderer.h"

namespace svi::test {

struct VoxelErrors {
    double rms = 0, max = 0;
    uint64_t voxels = 0;
};

/// Calls fn(p, voxel, level, values) for every `stride`-th texel (x fastest,
/// apron included) of every resident slot of `technique`'s cache, with
/// `spacing` slot voxels per texel and `channels` values per texel: texel j
/// stands at level voxel b B + spacing (j − 1) + (spacing − 1)/2 per axis
/// (clamped to the level), `voxel` the one holding it, p its level-0 index
/// position. readOnly: only the texels a visible sample of the ray caster
/// reads (DevicePool::texelRead; a read-only cache such as lao's computes
/// no others). Returns the texels visited.
template <class Fn>
uint64_t forEachCacheTexel(render::Renderer& r, const illumination::Technique& technique, const sparse::StoreInfo& info,
                           uint32_t spacing, uint32_t channels, uint32_t stride, const Fn& fn, bool readOnly = false) {
    const auto* cache = r.cache(technique);
    EXPECT_NE(cache, nullptr);
    if (!cache) return 0;
    const auto& pool = r.pool().pool();
    const uint32_t B = info.brickSize, edge = B / spacing + 2;
    const size_t texels = size_t(edge) * edge * edge;
    uint64_t visited = 0;
    for (uint32_t slot = 0; slot < pool.layout().capacity; ++slot) {
        const auto key = pool.keyOfSlot(slot);
        if (!key) continue;
        const auto values = cache->values(slot);
        EXPECT_EQ(values.size(), texels * channels) << "slot " << slot;
        if (values.size() != texels * channels) continue;
        const auto& lv = info.levels[key->level].dims;
        const double s = std::ldexp(1.0, int(key->level));
        const int64_t b[3] = {key->x, key->y, key->z};
        for (size_t i = 0; i < texels; i += stride) {
            const uint32_t loc[3] = {uint32_t(i % edge), uint32_t(i / edge % edge), uint32_t(i / edge / edge)};
            if (readOnly && !r.pool().texelRead(slot, {loc[0], loc[1], loc[2]}, spacing)) continue;
            std::array<int64_t, 3> voxel;
            glm::dvec3 p;
            for (int a = 0; a < 3; ++a) {
                const double v = std::clamp(double(b[a] * B) + double(spacing) * (double(loc[a]) - 1) + (spacing - 1) / 2.0,
                                            0.0, double(lv[a]) - 1);
                voxel[a] = int64_t(std::floor(v));
                p[a] = s * v + (s - 1) / 2;
            }
            fn(p, voxel, key->level, values.data() + i * channels);
            ++visited;
        }
    }
    return visited;
}

/// `want(p, voxel, level)`: the expected value at level-0 index position p,
/// the centre of `voxel` of `level` (a slot voxel u is brick voxel u − 1,
/// clamped to the level, like the atlas's aprons).
template <class Want>
VoxelErrors cacheErrors(render::Renderer& r, const illumination::Technique& technique, const sparse::StoreInfo& info,
                        uint32_t stride, const Want& want, bool readOnly = false, uint32_t spacing = 1) {
    VoxelErrors e;
    double sum = 0;
    e.voxels = forEachCacheTexel(r, technique, info, spacing, 1, stride,
                                 [&](const glm::dvec3& p, const std::array<int64_t, 3>& voxel, uint32_t level, const float* v) {
                                     const double d = v[0] - want(p, voxel, level);
                                     sum += d * d;
                                     e.max = std::max(e.max, std::abs(d));
                                 },
                                 readOnly);
    e.rms = e.voxels ? std::sqrt(sum / e.voxels) : 0;
    return e;
}

/// What a progressive cache's frames must show once the first (on the coarse
/// cache) and the second (the refinement) are rendered by `r`: the second
/// is `full` (a plain render) bit for bit and the first is not, a third
/// frame updates nothing, and a fresh renderer converges in those two frames
/// to the same image.
inline void expectRefinedInTheNextFrame(gpu::Context& ctx, const sparse::Store& store, const render::TransferFunction& tf,
                                        render::Renderer& r, const render::FrameSettings& fs,
                                        const render::FrameResult& first, const render::FrameResult& second,
                                        const render::FrameResult& full) {
    EXPECT_EQ(second.rgba, full.rgba) << "refined equals a plain render";
    EXPECT_NE(first.rgba, full.rgba);
    EXPECT_EQ(r.render(fs).updateSeconds, 0) << "refined once, then final";
    render::Renderer converging(ctx);
    converging.setVolume(store, tf);
    const auto c = converging.renderConverged(fs, 8);
    EXPECT_TRUE(c.converged);
    EXPECT_EQ(c.frames, 2u);
    EXPECT_EQ(c.rgba, full.rgba);
}

}  // namespace svi::test
