// BrickAssembler: builds the atlas content of one slot, a brick of some level
// with its 1-voxel apron taken from the neighbouring bricks of the same level
// (clamped at the volume border, so every voxel outside the volume repeats the
// nearest voxel inside). Trilinear interpolation inside a slot then equals
// interpolation of the whole level: no seams at brick borders.
//
// Neighbour bricks are decoded through a small LRU cache of decoded bricks, so
// assembling a level in z, y, x order decodes each brick about once.
#pragma once

#include <array>
#include <cstdint>
#include <list>
#include <memory>
#include <span>
#include <unordered_map>
#include <vector>

#include "sparse/store.h"
#include "streaming/atlas_format.h"

namespace svi::streaming {

class BrickAssembler {
public:
    /// cacheBricks: decoded bricks kept (each brickSize^3 floats).
    BrickAssembler(const sparse::Store& store, AtlasEncoding encoding, size_t cacheBricks);

    /// Writes the slot words of `key` (slotStrideWords of them) into `out`.
    void assemble(const sparse::BrickKey& key, std::span<uint32_t> out);

    /// Value range the samples in `key`'s region can take: the union of the
    /// [min, max] of the brick and its 26 neighbours of the same level
    /// (the background value for bricks that are not stored).
    std::array<double, 2> neighbourhoodRange(const sparse::BrickKey& key) const;

    uint64_t decodedBricks() const { return decoded_; }

private:
    const std::vector<float>& brick(uint32_t level, uint32_t x, uint32_t y, uint32_t z);

    const sparse::Store& store_;
    AtlasEncoding encoding_;
    size_t capacity_;
    uint64_t decoded_ = 0;
    std::list<uint64_t> lru_;
    struct Entry { std::vector<float> voxels; std::list<uint64_t>::iterator pos; };
    std::unordered_map<uint64_t, Entry> cache_;
    std::vector<std::byte> scratch_;
};

/// Decodes native store voxels to float (x fastest), converting the store's type.
void decodeVoxels(sparse::ValueType type, std::span<const std::byte> in, std::span<float> out);

}  // namespace svi::streaming
