// walkBricks: the path a compute pass takes through a store out of core.
// Illumination passes (local ambient occlusion, piecewise light integration,
// SH visibility) read each brick with a halo of neighbouring voxels and write
// a result per brick; this visits the bricks of one level in a chosen order
// (storage order, or front to back along a direction, so a sweep along the
// light sees every brick after the bricks upstream of it) and hands each one
// over decoded to float with its halo.
//
// Memory goes through the ledger: the bricks through the HostCache (whose
// capacity is reserved already) and the neighbourhood buffer under
// "brick walk". The walk holds one neighbourhood at a time and prefetches the
// next brick's through the cache's loader threads while the caller works.
//
// Corrupt bricks (svi::CorruptBrick) are skipped and counted; a corrupt
// neighbour is treated like the volume border (its side of the halo repeats
// the brick's edge), as in BrickAssembler.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <vector>

#include "sparse/store.h"
#include "streaming/host_cache.h"
#include "streaming/memory_budget.h"

namespace svi::streaming {

/// One brick and its halo, decoded to float (the store's values, no atlas
/// quantisation). Voxel (x, y, z) brick-local, each in [-halo, B + halo):
/// at(x, y, z). Outside the volume the nearest voxel inside repeats.
class Neighbourhood {
public:
    const sparse::BrickKey& key() const { return key_; }
    uint32_t halo() const { return halo_; }
    /// Voxels per axis: brickSize + 2 halo.
    uint32_t edge() const { return edge_; }
    float at(int x, int y, int z) const {
        const int h = int(halo_);
        return voxels_[size_t(x + h) + size_t(edge_) * (size_t(y + h) + size_t(edge_) * size_t(z + h))];
    }
    /// All edge()^3 voxels, x fastest, starting at (-halo, -halo, -halo).
    std::span<const float> voxels() const { return voxels_; }

private:
    friend struct NeighbourhoodBuilder;
    sparse::BrickKey key_;
    uint32_t halo_ = 0, edge_ = 0;
    std::span<float> voxels_;
};

struct WalkOptions {
    uint32_t level = 0;
    /// Voxels of neighbourhood on each side, 0 .. brickSize.
    uint32_t halo = 1;
    /// Visit in increasing dot(brick centre, direction) (front to back along
    /// it; ties in storage order). None: storage order, z, then y, then x.
    std::optional<std::array<double, 3>> direction;
    /// Visit in increasing order(brick) instead (ties in storage order): a
    /// sweep outwards from a point, say. Takes precedence over `direction`.
    std::function<double(const sparse::BrickKey&)> order;
    /// Which bricks to visit; default: the stored ones (not background).
    std::function<bool(const sparse::BrickKey&)> filter;
};

struct WalkStats {
    uint64_t visited = 0;
    uint64_t corrupt = 0;  // bricks skipped because they fail their checksum
};

/// The bricks a walk visits, in its order.
std::vector<sparse::BrickKey> walkOrder(const sparse::Store& store, const WalkOptions& options);

/// Visits every brick of walkOrder(). Throws InputError for a bad level or
/// halo, BudgetError when the ledger cannot hold the neighbourhood buffer.
WalkStats walkBricks(HostCache& cache, MemoryBudget& ledger, const WalkOptions& options,
                     const std::function<void(const Neighbourhood&)>& visit);

}  // namespace svi::streaming
