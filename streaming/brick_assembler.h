// BrickAssembler: builds the atlas content of one slot, a brick of some level
// with its 1-voxel apron taken from the neighbouring bricks of the same level
// (clamped at the volume border, so every voxel outside the volume repeats the
// nearest voxel inside). Trilinear interpolation inside a slot then equals
// interpolation of the whole level: no seams at brick borders.
//
// Neighbour bricks come from the HostCache (native type, pinned while a slot
// is built), so assembling neighbouring bricks decodes each brick about once.
// A corrupt neighbour is treated like the volume border (its side of the
// apron repeats the brick's own edge); a corrupt brick itself is not
// assembled (assemble() returns false) and the caller keeps a coarser level.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "sparse/store.h"
#include "streaming/atlas_format.h"
#include "streaming/host_cache.h"

namespace svi::streaming {

class BrickAssembler {
public:
    BrickAssembler(HostCache& cache, AtlasEncoding encoding);

    /// Writes the slot words of `key` (slotStrideWords of them) into `out`;
    /// false (out untouched) when the brick itself is corrupt. Aprons always
    /// hold this level's voxels: where a neighbouring region renders from
    /// another level, the ray caster blends the two (sampleVolume in
    /// shaders/common.glsl), so a slot does not depend on the selection.
    bool assemble(const sparse::BrickKey& key, std::span<uint32_t> out);

    /// Value range the samples in `key`'s region can take: the union of the
    /// [min, max] of the brick and its 26 neighbours of the same level
    /// (the background value for bricks that are not stored).
    std::array<double, 2> neighbourhoodRange(const sparse::BrickKey& key) const;

private:
    template <class T>
    void fill(const sparse::BrickKey& key, const std::array<const std::byte*, 27>& bricks,
              const std::array<std::array<int, 258>, 3>& nb, const std::array<std::array<int, 258>, 3>& local,
              std::span<uint32_t> out) const;

    HostCache& cache_;
    AtlasEncoding encoding_;
};

/// Free form of BrickAssembler::neighbourhoodRange (store statistics only).
std::array<double, 2> neighbourhoodRange(const sparse::Store& store, const sparse::BrickKey& key);

/// Decodes native store voxels to float (x fastest), converting the store's type.
void decodeVoxels(sparse::ValueType type, std::span<const std::byte> in, std::span<float> out);

}  // namespace svi::streaming
