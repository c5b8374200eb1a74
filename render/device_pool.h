// DevicePool: the brick pool on the device. Decides which bricks the current
// transfer function needs (every brick whose neighbourhood holds a value with
// non-zero opacity), assembles them with aprons (streaming::BrickAssembler)
// into the slots of a streaming::BrickPool and uploads the atlas parts and
// the page table. Everything needed is resident in this version; when the
// needed slots exceed the budget, the next coarser level is tried.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "render/buffer.h"
#include "render/context.h"
#include "render/transfer_function.h"
#include "sparse/store.h"
#include "streaming/atlas_format.h"
#include "streaming/brick_pool.h"

namespace svi::render {

struct PoolOptions {
    uint32_t level = 0;          // finest level to use
    uint64_t budgetBytes = 0;    // atlas bytes; 0: device limits only
    std::function<void(const std::string&)> log;
};

class DevicePool {
public:
    /// Throws InputError when not even the coarsest level fits the budget,
    /// VulkanFailure when the device refuses a buffer.
    DevicePool(Context& ctx, const sparse::Store& store, const TransferFunction& tf, const PoolOptions& options);

    const streaming::BrickPool& pool() const { return *pool_; }
    const streaming::AtlasEncoding& encoding() const { return encoding_; }
    uint32_t level() const { return level_; }
    const Buffer& pageTable() const { return pageTable_; }
    /// Atlas part i, or part 0 (or a placeholder) for bindings beyond the parts.
    const Buffer& atlasPart(uint32_t i) const;
    uint64_t deviceBytes() const;
    double buildSeconds() const { return buildSeconds_; }
    uint64_t bricksVisible() const { return visible_; }

private:
    std::unique_ptr<streaming::BrickPool> pool_;
    streaming::AtlasEncoding encoding_;
    uint32_t level_ = 0;
    uint64_t visible_ = 0;
    Buffer pageTable_;
    std::vector<Buffer> parts_;
    Buffer placeholder_;
    double buildSeconds_ = 0;
};

}  // namespace svi::render
