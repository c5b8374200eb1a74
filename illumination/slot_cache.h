// SlotCache: an illumination cache on the atlas's slot grid. By default one
// R16 UNORM value per voxel of every resident slot, apron included, in an
// image with the atlas's extent, so that a shader reads a voxel's cache value
// through the same page entry and trilinear weights as its data value
// (SlotCell and fetchTrilinear in shaders/common.glsl). A cache may instead
// hold several channels per texel (layers of RGBA images: sh's coefficients)
// and a coarser grid: `spacing` slot voxels per texel along each axis, B/spacing
// + 2 texels per slot edge (an apron texel on each side). It remembers which
// brick each slot's values belong to, so a streaming pool's new arrivals are
// computed and nothing else, and it runs the compute passes that fill it.
//
// A pass is a compute shader with the bindings of slotPassBindings(): the
// ray caster's 0 (frame), 1 (page table), 2 (transfer-function table),
// 6 (requests), 7 (the slots' sub-block occupancy) and 8 (atlas), 11 (the batch: per slot uvec4(slot, level,
// brick x, brick y | brick z << 16)) and 13 (output: per slot of the batch,
// layer after layer, the slot's texels x fastest, packed into 32-bit words:
// two R16 values, one RGBA8 texel or half an RGBA16 one), plus its own. The
// dispatch has one invocation per R16 word (a texel pair) or per RGBA texel
// (writing it in every layer) in x, one slot of the batch per y.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>
#include <glm/vec3.hpp>

#include "gpu/image.h"
#include "gpu/pipeline.h"
#include "illumination/technique.h"
#include "shaders/shared/frame_params.h"
#include "sparse/store.h"
#include "streaming/brick_walk.h"
#include "streaming/memory_budget.h"

namespace svi::illumination {

std::vector<gpu::BindingSpec> slotPassBindings(std::vector<gpu::BindingSpec> own);

/// World direction w as the level-0 index displacement per world unit (A^-1 w).
gpu::vec4 toIndex(const gpu::FrameParams& f, const glm::dvec3& w);
/// World position p as the level-0 index position (A^-1 (p - origin)), w = 1.
gpu::vec4 toIndexPosition(const gpu::FrameParams& f, const glm::dvec3& p);

/// A slot pass's specialisation constants (shaders/slot_pass.glsl): 0 the
/// level blend where the pool needs it, 1 the R16G16B16A16 output, 2
/// readOnly: only the texels a visible sample of the ray caster reads are
/// computed (for a cache that only the frame reads, as lao's; a cache that
/// another pass reads anywhere, as pwi's segments, needs them all), 3 the
/// RGBA output UNORM rather than SNORM, 4 the texel spacing of an R16 cache
/// (SlotCacheFormat::spacing).
std::vector<uint32_t> slotPassSpecialization(const VolumeOnDevice& v, bool rgba, bool readOnly = false,
                                             bool unorm = false, uint32_t spacing = 1);
/// Whether a pass over this pool samples with the level blend (constant 0
/// above): the pool streams or has level seams, as the ray caster decides.
bool passBlends(const VolumeOnDevice& v);

/// Lavapipe ends a shader invocation's loops once it has run
/// gpu::Context::loopLimit() iterations in all, silently: a cache pass past
/// it comes out cut short (lao with 1024 directions of 62 segments had half
/// the A of 256; sh with 4096 directions a third of 1024's light). Throws
/// InputError naming `option` where an invocation that computes `texels`
/// texels, each from `directions` rays of at most `steps` steps (each step's
/// sample blended over 7 neighbours where `blended` and the pass blends),
/// could pass the limit; `remedy` says what else to change.
void refusePastLoopLimit(const VolumeOnDevice& v, uint64_t texels, uint64_t directions, uint64_t steps, bool blended,
                         const std::string& option, const std::string& remedy);

/// What ao_update.comp's rays sample beyond lao's far distance (--ao-far,
/// the paper's coarser levels farther from x): one whole coarser level of
/// the store, dense, in the atlas's codes, with one texel more per axis that
/// repeats the border (so a trilinear cell never leaves the image). It is
/// built from the store a z-slab at a time and kept while store and level
/// stay; the image is in the ledger as "lao far field", the build's host and
/// staging bytes too while it runs. Level 0: none (no image).
class FarField {
public:
    /// Throws BudgetError when the level does not fit what the ledger has left.
    void fit(const VolumeOnDevice& v, uint32_t level);
    const gpu::Image& image() const { return image_; }
    uint64_t bytes() const { return level_ ? image_.bytes() : 0; }
    bool active() const { return level_ > 0; }

private:
    const sparse::Store* store_ = nullptr;
    uint32_t level_ = 0;
    gpu::Image image_;
    std::optional<streaming::Reservation> reservation_;
};

/// The pipeline of shaders/ao_update.comp (transmittance along a set of
/// directions: lao, and pwi's segments; rgba: with the rays' emission, for
/// a cache of that format) for this specialisation, from v.pipelines.
/// With a far field (lao's --ao-far, an active FarField) the module
/// ao_update_far, with `far` bound as binding 14. dense: the module reading
/// the brick's data as a dense neighbourhood (..._dense: DenseNeighbourhood,
/// the caller's to bind) instead of through the page table.
gpu::ComputePipeline& aoUpdatePass(const VolumeOnDevice& v, const FarField* far = nullptr, bool rgba = false,
                                   bool readOnly = false, uint32_t spacing = 1, bool dense = false);

/// A brick's data as a dense neighbourhood on the device, for the passes
/// that walk the store out of core (shaders/dense_source.glsl: pwi's light
/// sweep, lao in a streaming pool): a walkBricks neighbourhood encoded in
/// the atlas's codes (as the pool's slots hold them) in a 3D image, binding
/// 21, and where it lies, binding 25. Its image and staging are in the
/// ledger (v.memory) as `owner` while it lives.
class DenseNeighbourhood {
public:
    /// Throws BudgetError when the ledger cannot hold it.
    DenseNeighbourhood(const VolumeOnDevice& v, uint32_t halo, const std::string& owner);
    /// Bytes it holds for bricks of B^3 with `halo` voxels around them, for
    /// holding back before a pool exists (the image's rows padded to 64 bytes
    /// and slices to 4 rows, lavapipe's tiling; the constructor reserves what
    /// the driver asks).
    static uint64_t bytes(uint32_t B, uint32_t halo, uint32_t bytesPerVoxel);
    /// Encodes `n` into the staging buffer and says where it lies; record()
    /// then copies it into the image, before the pass that reads it.
    void set(const streaming::Neighbourhood& n);
    void record(VkCommandBuffer cb) const;
    void bind(gpu::ComputePipeline& pipe) const;

private:
    const VolumeOnDevice& v_;
    uint32_t halo_, edge_;
    std::optional<streaming::Reservation> held_;
    gpu::Image image_;
    gpu::Buffer staging_, block_;
    std::vector<std::byte> codes_;
};

/// What a cache texel holds and how densely texels sit in a slot.
struct SlotCacheFormat {
    VkFormat format = VK_FORMAT_R16_UNORM;  // R16_UNORM, R8G8B8A8_SNORM, R16G16B16A16_SNORM or _UNORM
    uint32_t layers = 1;                    // images, each the whole slot grid
    uint32_t spacing = 1;                   // slot voxels per texel along an axis: 1, 2, 4, ... < B
    bool operator==(const SlotCacheFormat&) const = default;
    uint32_t channels() const;   // per texel, all layers together
    uint32_t texelBytes() const; // of one layer
    /// Bytes of all layers per voxel of a slot of (B + 2)^3: what a cache in
    /// this format adds to each atlas voxel (Technique::cacheBytesPerVoxel).
    double bytesPerSlotVoxel(uint32_t brickSize) const;
};

/// N unit directions spread evenly over the sphere (spherical Fibonacci,
/// docs/rendering.md "lao").
std::vector<glm::dvec3> fibonacciDirections(uint32_t n);

/// The direction counts of a progressive cache (--ao-progressive,
/// --sh-progressive), first update to last: each 4x the one before, ending
/// at n, starting from the smallest n / 4^k of at least 4 (n / 4 when that
/// is less). 16: {4, 16}; 64: {4, 16, 64}; 48: {12, 48}; below 4: {n}.
std::vector<uint32_t> progressiveDirections(uint32_t n);

class SlotCache {
public:
    explicit SlotCache(std::string owner, SlotCacheFormat format = {}) : owner_(std::move(owner)), format_(format) {}
    /// A new format drops every value (the next fit makes the images again).
    void setFormat(const SlotCacheFormat& f);
    const SlotCacheFormat& format() const { return format_; }
    /// Texels per slot edge: B / spacing + 2.
    uint32_t texelEdge(const streaming::BrickPool& pool) const;
    /// Matches the image to the atlas (a new pool: everything stale), its
    /// bytes reserved in the ledger as the owner; throws BudgetError.
    void fit(const VolumeOnDevice& v);
    void invalidate();
    /// How far beyond its brick's footprint a slot's values read the volume
    /// through the page table: `level0` level-0 voxels plus `own` voxels of
    /// the slot's level (the apron and the trilinear cell). Without one (the
    /// default) a slot's values are its brick's alone. With one they also
    /// depend on the page entries of the bricks within reach, its own
    /// footprint's included, and a slot is stale when one of those changed
    /// since it was computed: a streamed neighbour arrived, or gave way to a
    /// coarser stand-in.
    void setReach(uint32_t level0, uint32_t own) { reach_ = {level0, own}; }
    /// Resident slots whose values are not those of the brick in them now
    /// (another brick, or with a reach other neighbours).
    std::vector<uint32_t> stale(const streaming::BrickPool& pool) const;
    /// Fills the slots of `todo` whose bricks the cache file (v.cacheFile)
    /// holds under `key` from it, and returns the others. `key` names the
    /// inputs the values depend on beyond the store, the transfer function
    /// and the texel format (the technique's parameters, the light); empty,
    /// or no cache file: nothing is loaded.
    std::vector<uint32_t> load(const VolumeOnDevice& v, std::span<const uint32_t> todo, const std::string& key,
                               bool keepValues);
    /// Runs `pipe` over `slots` in batches of at most 4 MiB of output,
    /// copying each batch into the image. Binds the common bindings; the
    /// caller has bound the pass's own. keepValues: a host copy per slot.
    /// With a cache file and a key, each computed brick is added to it.
    /// Returns the seconds it took (0 for no slots).
    double compute(const VolumeOnDevice& v, gpu::ComputePipeline& pipe, std::span<const uint32_t> slots,
                   bool keepValues, const std::string& key = {});
    /// Bricks filled from the cache file and bricks computed, since the cache was made.
    uint64_t loaded() const { return loaded_; }
    uint64_t computedBricks() const { return computedCount_; }

    const gpu::Image& image(uint32_t layer = 0) const { return images_[layer]; }
    uint64_t bytes() const;
    uint64_t bricks() const;
    /// Per texel (x fastest) its channels() values, decoded to floats.
    std::vector<float> values(uint32_t slot) const;

    /// The cache file's section key: `key` and the inputs every cache shares
    /// (a pass that writes this cache's records itself files them under it).
    std::string fileKey(const VolumeOnDevice& v, const std::string& key) const;

private:
    // Slots per batch of `slotWords` words each, for `count` slots: at most
    // 4 MiB, fewer where the ledger has less left (at least one); hostCopy:
    // the batch's words also held on the host.
    uint32_t batchSlots(const VolumeOnDevice& v, uint64_t slotWords, size_t count, bool hostCopy) const;
    // Per layer, the copy of each slot's words (slot b of the batch at
    // b * slotWords) to its place in the image.
    std::vector<std::vector<VkBufferImageCopy>> regions(const streaming::BrickPool& pool, std::span<const uint32_t> slots,
                                                        uint64_t slotWords) const;

    // What a slot's values read around it: the page entries of the level-0
    // bricks within the reach of the brick's footprint, hashed (0 without a
    // reach, or in a resident pool).
    uint64_t neighbourhood(const streaming::BrickPool& pool, const sparse::BrickKey& key) const;
    void markComputed(const streaming::BrickPool& pool, uint32_t slot);

    std::string owner_;
    SlotCacheFormat format_;
    std::array<uint32_t, 2> reach_{0, 0};  // setReach: level-0 voxels, voxels of the slot's level
    bool streaming_ = false;                // the pool of the last fit streams (VolumeOnDevice::streaming)
    std::vector<uint64_t> neighbours_;  // per slot, neighbourhood() when computed
    std::vector<gpu::Image> images_;
    std::optional<streaming::Reservation> reservation_;
    std::vector<std::optional<sparse::BrickKey>> computed_;  // per slot
    std::map<uint32_t, std::vector<uint32_t>> kept_;  // the pass's words
    uint64_t loaded_ = 0, computedCount_ = 0;
};

}  // namespace svi::illumination
