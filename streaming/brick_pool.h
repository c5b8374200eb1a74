// BrickPool: the host-side bookkeeping of the brick pool's atlas (the pool
// itself, with its device side, is DevicePool in device_pool.h).
//
// The atlas is one 3D image of fixed-size slots, each holding one brick of
// any level with a 1-voxel apron: (B+2)^3 voxels, voxel (0,0,0) of a slot
// being brick voxel (-1,-1,-1). Slots sit in a grid of gx x gy x gz slots,
// slot s at grid cell (s % gx, (s / gx) % gy, s / (gx * gy)). gx and gy are
// powers of two, so the shader finds a slot's cell with shifts and masks;
// gz takes the rest, so a pool wastes less than one layer of gx * gy slots.
// One image is bounded by the device's maxImageDimension3D per axis and its
// maxMemoryAllocationSize (lavapipe: 4096 and 2 GiB).

// The page table has one 32-bit entry per level-0 brick (x fastest; encoding
// in shaders/shared/frame_params.h): which slot holds the data there, at
// which level, and whether the transfer function makes it visible. A coarse
// brick covers 2^level level-0 bricks per axis, all pointing to its slot.
//
// Slots are acquired and released independently, so the streaming layer can
// replace bricks without rebuilding the pool. Nothing here knows Vulkan.
//
// Streaming: each level-0 brick has a target (the level selected for it, or
// invisible). refresh(key) points every entry key covers at the finest
// resident brick at or above the entry's target level, its ancestor, and
// sets the refine bit while that is coarser than the target; so removing or
// adding a brick never leaves an entry pointing at a free slot, and a frame
// rendered at any moment is complete.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "sparse/store.h"
#include "streaming/atlas_format.h"

namespace svi::streaming {

struct PoolLimits {
    uint32_t maxImageDim = 4096;                // maxImageDimension3D
    uint64_t maxAllocationBytes = 2ull << 30;   // maxMemoryAllocationSize
    uint64_t budgetBytes = 0;                   // atlas byte budget; 0: limits only
};

struct PoolLayout {
    uint32_t brickSize = 0;
    uint32_t slotEdge = 0;           // brickSize + 2 (apron)
    AtlasFormat format = AtlasFormat::U8;
    uint32_t slotStrideWords = 0;    // uint32 words of one slot's voxels, x fastest (staging)
    uint32_t log2GridX = 0, log2GridY = 0;
    uint32_t gridZ = 0;
    uint32_t capacity = 0;           // slots: 2^log2GridX * 2^log2GridY * gridZ

    uint32_t gridX() const { return 1u << log2GridX; }
    uint32_t gridY() const { return 1u << log2GridY; }
    uint64_t slotBytes() const { return uint64_t(slotEdge) * slotEdge * slotEdge * (format == AtlasFormat::U8 ? 1 : 2); }
    uint64_t totalBytes() const { return slotBytes() * capacity; }
    /// Voxels of the atlas image per axis.
    std::array<uint32_t, 3> extent() const { return {gridX() * slotEdge, gridY() * slotEdge, gridZ * slotEdge}; }
};

/// The layout for up to `wantedSlots` slots within `limits`. Capacity is at
/// least `wantedSlots` where the limits allow (the last layer of the grid may
/// round it up), smaller when the budget or the limits do not allow as many
/// (0 when not even one slot fits).
PoolLayout computeLayout(uint32_t brickSize, AtlasFormat format, uint64_t wantedSlots, const PoolLimits& limits);

/// Where a slot's voxel (0,0,0) sits in the atlas image.
struct SlotAddress {
    uint32_t x = 0, y = 0, z = 0;
};

uint64_t brickKeyHash(const sparse::BrickKey& k);

class BrickPool {
public:
    BrickPool(const PoolLayout& layout, std::array<uint32_t, 3> pageDims);

    const PoolLayout& layout() const { return layout_; }

    /// A free slot for `key` (which must not be resident); nothing when full.
    std::optional<uint32_t> acquire(const sparse::BrickKey& key);
    /// Frees the slot of `key` and clears the page entries pointing to it.
    void release(const sparse::BrickKey& key);
    std::optional<uint32_t> slotOf(const sparse::BrickKey& key) const;
    std::optional<sparse::BrickKey> keyOfSlot(uint32_t slot) const;
    SlotAddress address(uint32_t slot) const;
    uint32_t resident() const { return uint32_t(slotKeys_.size()); }

    /// Points every level-0 page entry that `key` covers to its slot (when
    /// resident) and sets their visible flag.
    void map(const sparse::BrickKey& key, bool visible);

    /// Target of every level-0 brick (x fastest): the level wanted there, or
    /// kInvisible (the transfer function makes it transparent: skipped, never
    /// loaded). Rebuilds the whole page table.
    static constexpr uint8_t kInvisible = 0xFF;
    void setTargets(std::vector<uint8_t> targets);
    const std::vector<uint8_t>& targets() const { return targets_; }
    bool streaming() const { return !targets_.empty(); }
    /// The brick the target asks for at level-0 page entry i.
    sparse::BrickKey targetKey(size_t i) const;
    /// The resident brick level-0 page entry i uses now, if any.
    std::optional<sparse::BrickKey> residentKey(size_t i) const;
    /// Recomputes the entries `key` covers (after acquiring or releasing it).
    void refresh(const sparse::BrickKey& key);
    size_t pageIndex(uint32_t x, uint32_t y, uint32_t z) const {
        return x + size_t(pageDims_[0]) * (y + size_t(pageDims_[1]) * z);
    }

    const std::array<uint32_t, 3>& pageDims() const { return pageDims_; }
    const std::vector<uint32_t>& pageTable() const { return page_; }
    /// Entries with kPageBlendBit set now.
    uint64_t blendEntries() const { return blendEntries_; }
    /// Whether a visible entry points to a slot of a level other than
    /// `level` (a stand-in with no neighbour of another level has no blend
    /// bit; phong's gradient stencil, shaders/common.glsl, needs the pool's level).
    bool mapsOtherLevels(uint32_t level) const;
    static uint32_t entry(std::optional<uint32_t> slot, uint32_t level, bool visible);

    /// Throws std::logic_error naming the broken invariant: slot maps are
    /// inverse, free list and resident slots partition the capacity, page
    /// entries point to resident slots of the right level, blend bits mark
    /// exactly the entries with a +side neighbour of another level; when
    /// streaming, each entry uses the finest resident ancestor of its target
    /// and its refine and visible bits say so.
    void checkInvariants() const;
    /// State as JSON text, for inspection.
    std::string dumpJson() const;

private:
    PoolLayout layout_;
    std::array<uint32_t, 3> pageDims_;
    uint32_t entryFor(uint32_t x, uint32_t y, uint32_t z) const;
    /// entry = fresh, with entry's blend bit kept until updateBlend.
    static void keepBlendBit(uint32_t& entry, uint32_t fresh);
    /// Whether entry (x, y, z) needs kPageBlendBit, from the entries now.
    bool needsBlend(uint32_t x, uint32_t y, uint32_t z) const;
    /// Sets the blend bits of the entries in [lo, hi) per axis and of those
    /// one below (whose +side neighbours these are).
    void updateBlend(std::array<uint32_t, 3> lo, std::array<uint32_t, 3> hi);
    void updateBlend(const sparse::BrickKey& key);

    std::vector<uint32_t> page_;
    std::vector<uint8_t> targets_;
    uint64_t blendEntries_ = 0;
    uint32_t levels_ = 1;  // levels above which no ancestor exists (from the page dims)
    std::vector<uint32_t> freeSlots_;  // popped from the back: low slots first
    std::unordered_map<uint64_t, uint32_t> keySlots_;
    std::unordered_map<uint32_t, sparse::BrickKey> slotKeys_;
};

}  // namespace svi::streaming
