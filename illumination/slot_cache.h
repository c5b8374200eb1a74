// SlotCache: an illumination cache on the atlas's slot grid. One R16 UNORM
// value per voxel of every resident slot, apron included, in an image with
// the atlas's extent, so that a shader reads a voxel's cache value through
// the same page entry and trilinear weights as its data value (SlotCell and
// fetchTrilinear in shaders/common.glsl). It remembers which brick each
// slot's values belong to, so a streaming pool's new arrivals are computed
// and nothing else, and it runs the compute passes that fill it.
//
// A pass is a compute shader with the bindings of slotPassBindings(): the
// ray caster's 0 (frame), 1 (page table), 2 (transfer-function table),
// 6 (requests) and 8 (atlas), 11 (the batch: per slot uvec4(slot, level,
// brick x, brick y | brick z << 16)) and 13 (output: per slot of the batch,
// (B+2)^3 values as unorm16 pairs, x fastest), plus its own.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "gpu/image.h"
#include "gpu/pipeline.h"
#include "illumination/technique.h"
#include "shaders/shared/frame_params.h"
#include "sparse/store.h"
#include "streaming/memory_budget.h"

namespace svi::illumination {

std::vector<gpu::BindingSpec> slotPassBindings(std::vector<gpu::BindingSpec> own);

/// World direction w as the level-0 index displacement per world unit (A^-1 w).
gpu::vec4 toIndex(const gpu::FrameParams& f, const glm::dvec3& w);

/// The pipeline of shaders/ao_update.comp (transmittance along a set of
/// directions: lao, and pwi's segments), made again when the pool's need
/// for the level blend changes.
gpu::ComputePipeline& aoUpdatePass(const VolumeOnDevice& v, std::unique_ptr<gpu::ComputePipeline>& pipe);

class SlotCache {
public:
    explicit SlotCache(std::string owner) : owner_(std::move(owner)) {}
    /// Matches the image to the atlas (a new pool: everything stale), its
    /// bytes reserved in the ledger as the owner; throws BudgetError.
    void fit(const VolumeOnDevice& v);
    void invalidate();
    /// Resident slots whose values are not those of the brick in them now.
    std::vector<uint32_t> stale(const streaming::BrickPool& pool) const;
    /// Runs `pipe` over `slots` in batches of at most 4 MiB of output,
    /// copying each batch into the image. Binds the common bindings; the
    /// caller has bound the pass's own. keepValues: a host copy per slot.
    void compute(const VolumeOnDevice& v, gpu::ComputePipeline& pipe, std::span<const uint32_t> slots, bool keepValues);

    const gpu::Image& image() const { return image_; }
    uint64_t bytes() const { return image_.bytes(); }
    uint64_t bricks() const;
    std::vector<float> values(uint32_t slot) const;

private:
    std::string owner_;
    gpu::Image image_;
    std::optional<streaming::Reservation> reservation_;
    std::vector<std::optional<sparse::BrickKey>> computed_;  // per slot
    std::map<uint32_t, std::vector<uint16_t>> kept_;
};

}  // namespace svi::illumination
