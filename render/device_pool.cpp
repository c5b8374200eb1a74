#include "render/device_pool.h"

#include <chrono>

#include "shaders/shared/frame_params.h"
#include "sparse/errors.h"
#include "streaming/brick_assembler.h"

namespace svi::render {

DevicePool::DevicePool(Context& ctx, const sparse::Store& store, const TransferFunction& tf, const PoolOptions& options) {
    auto t0 = std::chrono::steady_clock::now();
    const sparse::StoreInfo& info = store.info();
    encoding_ = streaming::chooseEncoding(info);
    streaming::PoolLimits limits;
    limits.maxBindingBytes = ctx.properties().limits.maxStorageBufferRange;
    limits.maxAllocationBytes = ctx.maxMemoryAllocationSize();
    limits.maxBindings = gpu::kMaxAtlasBindings;
    limits.budgetBytes = options.budgetBytes;
    if (options.level >= info.levels.size())
        throw InputError(store.path(), "--level", std::to_string(options.level) + " but the store has levels 0.." +
                                                      std::to_string(info.levels.size() - 1));

    std::vector<sparse::BrickKey> needed;
    streaming::PoolLayout layout;
    for (level_ = options.level;; ++level_) {
        const sparse::LevelInfo& lv = info.levels[level_];
        streaming::BrickAssembler ranges(store, encoding_, 27);
        needed.clear();
        for (uint32_t z = 0; z < lv.bricks[2]; ++z)
            for (uint32_t y = 0; y < lv.bricks[1]; ++y)
                for (uint32_t x = 0; x < lv.bricks[0]; ++x) {
                    sparse::BrickKey k{level_, x, y, z};
                    auto r = ranges.neighbourhoodRange(k);
                    if (tf.maxOpacity(r[0], r[1]) > 0) needed.push_back(k);
                }
        layout = streaming::computeLayout(info.brickSize, encoding_.format, needed.size(), limits);
        if (layout.capacity >= needed.size()) break;
        std::string msg = "level " + std::to_string(level_) + " needs " + std::to_string(needed.size()) + " bricks (" +
                          sparse::formatBytes(needed.size() * layout.slotBytes()) + "), the pool holds " +
                          std::to_string(layout.capacity) + " (budget " + sparse::formatBytes(options.budgetBytes) +
                          ", " + std::to_string(limits.maxBindings) + " bindings of at most " +
                          sparse::formatBytes(std::min(limits.maxBindingBytes, limits.maxAllocationBytes)) + ")";
        if (level_ + 1 >= info.levels.size() || level_ + 1 >= gpu::kMaxLevels)
            throw InputError(store.path(), "--budget", msg + "; no coarser level left");
        if (options.log) options.log(msg + "; using level " + std::to_string(level_ + 1));
    }
    visible_ = needed.size();

    const auto& l0 = info.levels[0];
    pool_ = std::make_unique<streaming::BrickPool>(layout, std::array<uint32_t, 3>{l0.bricks[0], l0.bricks[1], l0.bricks[2]});
    std::vector<std::vector<uint32_t>> host(layout.parts);
    for (uint32_t p = 0; p < layout.parts; ++p) host[p].assign(layout.partBytes(p) / 4, 0u);
    const auto& lv = info.levels[level_];
    // Two brick layers in z plus a row: each neighbour is decoded about once.
    size_t cache = std::min<size_t>(size_t(lv.bricks[0] + 2) * (lv.bricks[1] + 2) * 2 + 64, 8192);
    streaming::BrickAssembler assembler(store, encoding_, cache);
    for (const auto& key : needed) {
        uint32_t slot = *pool_->acquire(key);
        auto addr = pool_->address(slot);
        assembler.assemble(key, std::span<uint32_t>(host[addr.part].data() + addr.wordOffset, layout.slotStrideWords));
        pool_->map(key, true);
    }
    pool_->checkInvariants();

    const VkBufferUsageFlags storage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    for (uint32_t p = 0; p < layout.parts; ++p) {
        parts_.emplace_back(ctx, layout.partBytes(p), storage, MemoryUse::Device);
        parts_.back().upload(std::as_bytes(std::span(host[p])));
        std::vector<uint32_t>().swap(host[p]);
    }
    placeholder_ = Buffer(ctx, 16, storage, MemoryUse::Device);
    const auto& page = pool_->pageTable();
    pageTable_ = Buffer(ctx, page.size() * 4, storage, MemoryUse::Device);
    pageTable_.upload(std::as_bytes(std::span(page)));
    buildSeconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const Buffer& DevicePool::atlasPart(uint32_t i) const {
    if (i < parts_.size()) return parts_[i];
    return parts_.empty() ? placeholder_ : parts_[0];
}

uint64_t DevicePool::deviceBytes() const {
    uint64_t b = pageTable_.size() + placeholder_.size();
    for (const auto& p : parts_) b += p.size();
    return b;
}

}  // namespace svi::render
