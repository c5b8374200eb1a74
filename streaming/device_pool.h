// DevicePool: the brick pool, whole. Selects a level for every brick (the
// finest level, from --level down, whose visible bricks fit the atlas; a
// brick is visible when its neighbourhood holds a value with non-zero
// opacity), assembles bricks with aprons (BrickAssembler, through the
// HostCache) into the slots of its BrickPool (brick_pool.h: the slot grid
// and page table as plain host bookkeeping, beside it in this folder), and
// keeps the atlas image and the page table on the device.
//
// Every byte it holds is reserved in one MemoryBudget (owners
// "device atlas", "device page table", "host page table", "host brick cache",
// "store reader cache", "upload staging"). On a CPU device (lavapipe) device
// memory is host memory and goes into the same ledger as the host caches;
// on a GPU the device buffers go into a device ledger bounded by budgetBytes.
//
// Two modes:
//  - resident (default): every selected brick is loaded before the first frame;
//    with a level-of-detail tolerance and a view, the selected bricks are a
//    cut (selectLod) that leaves coarse what the image does not
//    need, else every visible brick of one level;
//  - streaming: the atlas gets what the ledger leaves (at most every visible
//    brick of the finest level); select() picks a level per brick for a view
//    (selectLod: TF distortion x screen footprint, within the
//    atlas); only the top level (one brick covering the volume) is loaded up
//    front; after each frame service() reads which bricks the rays entered
//    (the request buffer), loads the selected level where an ancestor stood
//    in, and evicts the least recently used bricks, unselected ones first.
// Either way a corrupt brick is reported and its region falls back to the
// coarser level (the page table points to the ancestor), never a crash.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/image.h"
#include "sparse/store.h"
#include "streaming/atlas_format.h"
#include "streaming/brick_assembler.h"
#include "streaming/brick_pool.h"
#include "streaming/host_cache.h"
#include "streaming/lod.h"
#include "streaming/memory_budget.h"

namespace svi::streaming {

/// What the pool needs of the transfer function (render::TransferFunction
/// gives it): the colour and opacity at a data value (the level-of-detail
/// distortion), the largest opacity over a value range (which bricks and
/// sub-blocks are visible), and the value range of its control points (the
/// padding of a sub-block's range by a table cell).
struct PoolTransfer {
    std::function<std::array<double, 4>(double)> colour;
    std::function<double(double, double)> maxOpacity;
    double lo = 0, hi = 0;
};

struct PoolOptions {
    uint32_t level = 0;          // finest level to use
    uint64_t budgetBytes = 0;    // atlas bytes at most (--device-memory); 0: what the ledger leaves
    /// The ledger (--memory); must outlive the pool. Null: the pool accounts
    /// in an unlimited one of its own.
    MemoryBudget* memory = nullptr;
    /// Bytes the caller will still need from the ledger after the pool is
    /// built (frame buffers): held back when sizing caches and the atlas.
    uint64_t reserveBytes = 0;
    bool stream = false;         // see the header comment
    uint32_t maxLoadsPerFrame = 0;  // streaming: bricks loaded between two frames; 0: all requested
    /// Bytes per atlas voxel a technique's cache will need beside the atlas
    /// (Technique::cacheBytesPerVoxel): the atlas leaves them room.
    double cacheBytesPerVoxel = 0;
    unsigned loaderThreads = 1;  // host cache loader threads
    /// Resident, with lodView: the bricks loaded are the cut for that view
    /// at this LodRequest::tolerance (streaming: select()'s).
    double lodTolerance = 0;
    std::optional<LodView> lodView;
    std::function<void(const std::string&)> log;
    /// Whether the ray caster skips the sub-blocks of a slot that the
    /// transfer function makes invisible (false: every sub-block marked
    /// visible, for tests that the skip changes nothing but the samples taken).
    bool subBlockSkip = true;

    /// Whether a resident pool holds the cut (lodTolerance, lodView).
    bool residentCut() const { return !stream && lodTolerance > 0 && lodView; }
};

/// What service() did after one frame.
struct FrameFeedback {
    uint64_t touched = 0;    // visible level-0 bricks rays entered
    uint64_t satisfied = 0;  // of those, at their selected level already
    uint64_t wanted = 0;     // distinct bricks requested (selected level missing)
    uint64_t loaded = 0;     // bricks uploaded after the frame
    uint64_t evicted = 0;
    bool budgetLimited = false;  // some requested brick found no slot
};

struct PoolTotals {
    uint64_t loads = 0, evictions = 0, corrupt = 0, touched = 0, satisfied = 0;
};

class DevicePool {
public:
    /// Throws InputError for a bad level, BudgetError when the
    /// budget cannot hold even the coarsest level, VulkanFailure when the
    /// device refuses a buffer.
    DevicePool(gpu::Context& ctx, const sparse::Store& store, const PoolTransfer& tf, const PoolOptions& options);
    ~DevicePool();

    const BrickPool& pool() const { return *pool_; }
    const AtlasEncoding& encoding() const { return encoding_; }
    /// Resident: the level of every visible brick. Streaming: the finest
    /// level the current selection renders from (selection() has the mix).
    uint32_t level() const { return level_; }
    const gpu::Buffer& pageTable() const { return pageTable_; }
    const gpu::Buffer& requests() const { return requests_; }
    /// Per slot, 64 bits: which of its 4x4x4 sub-blocks the transfer function
    /// may show (shaders/common.glsl, kSubBlocks); the ray caster skips the others.
    const gpu::Buffer& occupancy() const { return occupancyBuf_; }
    /// Whether a visible sample reads texel u (apron included, [0, B+1] per
    /// axis) of `slot`: u lies in the footprint of a sub-block marked visible
    /// (shaders/slot_pass.glsl, texelRead: the texels a read-only cache computes).
    /// With a spacing s > 1, texel u of a cache of B/s + 2 texels per slot
    /// edge: a visible sample's lattice cell holds it. A sample at slot
    /// coordinate x reads lattice texels floor(c) and floor(c) + 1,
    /// c = (x − h)/s + 1, h = 1 + (s − 1)/2 (latticeCell, shaders/common.glsl),
    /// so texel u is read from x in [h + s(u − 2), h + s·u): from the atlas
    /// cells s/2 + s(u − 2) to s/2 + s·u, taken one wider each side.
    bool texelRead(uint32_t slot, const std::array<uint32_t, 3>& u, uint32_t spacing = 1) const;
    /// The atlas image (streaming/brick_pool.h has its layout).
    const gpu::Image& atlas() const { return atlas_; }
    uint64_t deviceBytes() const;
    double buildSeconds() const { return buildSeconds_; }
    uint64_t bricksVisible() const { return visible_; }
    bool streaming() const { return options_.stream; }

    /// After a frame: reads the requests and loads what they ask for.
    FrameFeedback service();
    /// Streaming: selects the level of every brick for this view.
    void select(const LodView& view, double lodTolerance = 0);
    /// The current selection: per level, bricks and visible level-0 regions.
    const LodSelection& selection() const { return selection_; }
    const PoolTotals& totals() const { return totals_; }
    MemoryBudget& memory() { return *memory_; }
    MemoryBudget& deviceMemory() { return *deviceMemory_; }
    const MemoryBudget& deviceMemory() const { return *deviceMemory_; }
    bool deviceIsHostMemory() const { return deviceMemory_ == memory_; }
    const HostCache& hostCache() const { return *cache_; }
    HostCache& hostCache() { return *cache_; }
    std::vector<std::string> corruptReports() const { return cache_->corruptReports(); }
    /// Pool, page table and host cache state as JSON (--dump-cache).
    std::string dumpJson() const;
    /// Validates the pool and cache invariants (std::logic_error on failure).
    void checkInvariants() const;

private:
    /// Loads `keys` (those not resident), evicting bricks unused in this
    /// frame when the atlas is full. Uploads the page table when anything changed.
    FrameFeedback load(std::vector<sparse::BrickKey> keys);
    /// Assembles `key` into the staging ring for `slot`; false when corrupt.
    bool assembleInto(uint32_t slot, const sparse::BrickKey& key);
    /// Copies the staged bricks into the atlas (one submission).
    void flushUploads();
    bool isSelected(const sparse::BrickKey& key) const;
    std::optional<uint32_t> slotFor(const sparse::BrickKey& key, FrameFeedback& fb);

    gpu::Context& ctx_;
    const sparse::Store& store_;
    PoolOptions options_;
    std::unique_ptr<MemoryBudget> ownMemory_, ownDeviceMemory_;
    MemoryBudget* memory_ = nullptr;
    MemoryBudget* deviceMemory_ = nullptr;
    std::vector<Reservation> reservations_;
    std::unique_ptr<HostCache> cache_;
    std::unique_ptr<BrickAssembler> assembler_;
    std::unique_ptr<BrickPool> pool_;
    AtlasEncoding encoding_;
    uint32_t level_ = 0, topLevel_ = 0;
    uint64_t visible_ = 0;
    uint64_t frame_ = 1;
    std::vector<uint64_t> lastUsed_;  // per slot: frame a ray last touched it
    LodSelection selection_;
    std::function<std::array<double, 4>(double)> tfColour_;
    std::function<double(double, double)> tfMaxOpacity_;
    // Uploads go through a ring of staged slots, copied into the atlas in
    // one submission when it fills and after each load(): one fence wait per
    // kStagingSlots bricks rather than per brick (on a discrete GPU the atlas
    // is not host-visible; on lavapipe the copy is a memcpy).
    std::vector<uint32_t> assembled_;  // one slot's words
    gpu::Buffer staging_;
    uint32_t stagingSlots_ = 0;
    std::vector<VkBufferImageCopy> pendingCopies_;
    gpu::Buffer pageTable_, requests_;
    // Per slot its sub-blocks' visibility (occupancy()), set when a brick is
    // assembled into it, uploaded with the page table.
    void markOccupancy(uint32_t slot);
    void uploadPageTable();  // and the occupancy
    std::vector<uint32_t> occupancy_;
    gpu::Buffer occupancyBuf_;
    double tfPad_ = 0;  // value padding of a sub-block's range: a table cell and a code step
    gpu::Image atlas_;
    double buildSeconds_ = 0;
    PoolTotals totals_;
};

}  // namespace svi::streaming
