// A technique's cache checked voxel by voxel: every `stride`-th voxel (x
// fastest, apron included) of every resident slot against an expected
// value at the same point. Shared by the lao and pwi tests.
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

/// `want(p, voxel, level)`: the expected value at level-0 index position p,
/// the centre of `voxel` of `level` (a slot voxel u is brick voxel u − 1,
/// clamped to the level, like the atlas's aprons).
template <class Want>
VoxelErrors cacheErrors(render::Renderer& r, const illumination::Technique& technique, const sparse::StoreInfo& info,
                        uint32_t stride, const Want& want) {
    const auto* cache = r.cache(technique);
    EXPECT_NE(cache, nullptr);
    if (!cache) return {};
    const auto& pool = r.pool().pool();
    const uint32_t edge = pool.layout().slotEdge, B = info.brickSize;
    VoxelErrors e;
    double sum = 0;
    for (uint32_t slot = 0; slot < pool.layout().capacity; ++slot) {
        const auto key = pool.keyOfSlot(slot);
        if (!key) continue;
        const auto values = cache->values(slot);
        EXPECT_EQ(values.size(), size_t(edge) * edge * edge) << "slot " << slot;
        if (values.size() != size_t(edge) * edge * edge) continue;
        const auto& lv = info.levels[key->level].dims;
        const double s = std::ldexp(1.0, int(key->level));
        const int64_t b[3] = {key->x, key->y, key->z};
        for (size_t i = 0; i < values.size(); i += stride) {
            const uint32_t loc[3] = {uint32_t(i % edge), uint32_t(i / edge % edge), uint32_t(i / edge / edge)};
            std::array<int64_t, 3> voxel;
            glm::dvec3 p;
            for (int a = 0; a < 3; ++a) {
                voxel[a] = std::clamp<int64_t>(b[a] * B + loc[a] - 1, 0, int64_t(lv[a]) - 1);
                p[a] = s * double(voxel[a]) + (s - 1) / 2;
            }
            const double d = values[i] - want(p, voxel, key->level);
            sum += d * d;
            e.max = std::max(e.max, std::abs(d));
            ++e.voxels;
        }
    }
    e.rms = e.voxels ? std::sqrt(sum / e.voxels) : 0;
    return e;
}

}  // namespace svi::test
