#include "streaming/device_pool.h"

#include <algorithm>
#include <chrono>
#include <sstream>
#include <tuple>
#include <unordered_set>

#include "shaders/shared/frame_params.h"
#include "sparse/errors.h"

namespace svi::streaming {

namespace {

/// Reader cache under a byte limit: 1/32 of what the ledger has left, from
/// kMinReaderCacheBytes to kMaxReaderCacheBytes. It holds leaf indexes, about
/// 130 KiB per dense chunk of 16 x 16 bricks of 32^3: 1 MiB keeps the chunks
/// around a brick layer and its z neighbours open; more is better spent on
/// host-cache slots, which save decoding bricks twice.
constexpr uint64_t kMinReaderCacheBytes = 1ull << 20;
constexpr uint64_t kMaxReaderCacheBytes = 16ull << 20;

/// Host brick cache when the ledger is unlimited: enough bricks for two brick
/// layers plus a row of the finest level (assembling in z, y, x order then
/// decodes each brick about once), at most this many bricks.
constexpr uint64_t kMaxDefaultCacheBricks = 8192;

/// Sub-blocks per axis of a slot (kSubBlocks in shaders/common.glsl) and
/// the occupancy words a slot takes, one bit per sub-block (markOccupancy).
constexpr uint32_t kSubBlocks = 4;
constexpr uint32_t kOccupancyWords = (kSubBlocks * kSubBlocks * kSubBlocks + 31) / 32;
constexpr uint64_t kOccupancyBytesPerSlot = kOccupancyWords * 4;
/// Staging ring for atlas uploads: at most this many slots and bytes. Too few
/// and every brick waits on its own fence (a submission per brick on a GPU);
/// more costs ledger bytes that the caches could use.
constexpr uint32_t kMaxStagingSlots = 32;
constexpr uint64_t kMaxStagingBytes = 4ull << 20;

}  // namespace

DevicePool::DevicePool(gpu::Context& ctx, const sparse::Store& store, const PoolTransfer& tf, const PoolOptions& options)
    : ctx_(ctx), store_(store), options_(options) {
    auto t0 = std::chrono::steady_clock::now();
    const sparse::StoreInfo& info = store.info();
    if (options.level >= info.levels.size())
        throw InputError(store.path(), "--level", std::to_string(options.level) + " but the store has levels 0.." +
                                                      std::to_string(info.levels.size() - 1));
    encoding_ = chooseEncoding(info);
    topLevel_ = uint32_t(info.levels.size() - 1);

    // The ledgers: one for everything on a CPU device, else one for the host
    // and one for the device, bounded by --device-memory.
    const bool cpu = ctx.properties().deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU;
    if (!options.memory) ownMemory_ = std::make_unique<MemoryBudget>(0);
    memory_ = options.memory ? options.memory : ownMemory_.get();
    if (!cpu) ownDeviceMemory_ = std::make_unique<MemoryBudget>(options.budgetBytes);
    deviceMemory_ = cpu ? memory_ : ownDeviceMemory_.get();
    auto need = [&](MemoryBudget& b, uint64_t bytes, const std::string& owner) {
        auto r = b.reserve(bytes, owner);
        if (!r)
            throw BudgetError(owner + " needs " + sparse::formatBytes(bytes) + ", the budget has " +
                                         sparse::formatBytes(b.available()) + " of " + sparse::formatBytes(b.limit()) +
                                         " left");
        reservations_.push_back(std::move(*r));
    };
    auto hostLeft = [&] {
        uint64_t a = memory_->available();
        return a > options.reserveBytes ? a - options.reserveBytes : 0;
    };

    const auto& l0 = info.levels[0];
    const std::array<uint32_t, 3> pageDims{l0.bricks[0], l0.bricks[1], l0.bricks[2]};
    const uint64_t pages = uint64_t(pageDims[0]) * pageDims[1] * pageDims[2];
    // Host: page table (4 B), targets (1 B), request read-back (4 B) per level-0 brick.
    need(*memory_, pages * 9, "host page table");
    need(*deviceMemory_, pages * 8, "device page table");  // page table + request buffer
    const bool limited = memory_->limit() != 0;
    const uint64_t reader =
        limited ? std::clamp(hostLeft() / 32, kMinReaderCacheBytes, kMaxReaderCacheBytes)
                : sparse::kDefaultReaderCacheBytes;
    need(*memory_, reader, "store reader cache");
    store.setCacheLimit(reader);
    const uint64_t brickBytes = info.brickBytes();
    const auto& lf = info.levels[options.level];
    uint64_t cacheBytes = std::min<uint64_t>(uint64_t(lf.bricks[0] + 2) * (lf.bricks[1] + 2) * 2 + 64,
                                             kMaxDefaultCacheBricks) * brickBytes;
    const uint64_t minCache = (HostCache::kMinSlots + 2) * brickBytes;
    if (limited) cacheBytes = std::min(cacheBytes, std::max(hostLeft() / 8, minCache));
    cacheBytes = std::max(cacheBytes, minCache);
    cache_ = std::make_unique<HostCache>(store, *memory_, cacheBytes, options.loaderThreads);
    assembler_ = std::make_unique<BrickAssembler>(*cache_, encoding_);

    PoolLimits limits;
    limits.maxImageDim = ctx.properties().limits.maxImageDimension3D;
    limits.maxAllocationBytes = ctx.maxMemoryAllocationSize();
    const PoolLayout one = computeLayout(info.brickSize, encoding_.format, 1, limits);
    const uint64_t slotBytes = uint64_t(one.slotStrideWords) * 4;
    stagingSlots_ = uint32_t(std::clamp<uint64_t>(kMaxStagingBytes / slotBytes, 1, kMaxStagingSlots));
    need(*memory_, slotBytes * (stagingSlots_ + 1), "upload staging");
    assembled_.resize(slotBytes / 4);
    staging_ = gpu::Buffer(ctx, slotBytes * stagingSlots_, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, gpu::MemoryUse::Readback,
                           "upload staging");

    tfColour_ = tf.colour;
    tfMaxOpacity_ = tf.maxOpacity;

    // Level selection. Resident: the finest level from options.level whose
    // visible bricks, plus the top-level bricks standing in for them, fit
    // the atlas. Streaming: the atlas is sized for the finest level's visible
    // bricks (or what the budget allows) and select() mixes levels per brick.
    std::vector<sparse::BrickKey> keys;
    std::vector<uint8_t> targets;
    PoolLayout layout;
    const VkFormat atlasFormat = encoding_.format == AtlasFormat::U8 ? VK_FORMAT_R8_UNORM : VK_FORMAT_R16_UNORM;
    for (level_ = options.level;; ++level_) {
        const sparse::LevelInfo& lv = info.levels[level_];
        targets.assign(pages, BrickPool::kInvisible);
        std::vector<sparse::BrickKey> visible;
        const uint32_t n = 1u << level_;
        for (uint32_t z = 0; z < lv.bricks[2]; ++z)
            for (uint32_t y = 0; y < lv.bricks[1]; ++y)
                for (uint32_t x = 0; x < lv.bricks[0]; ++x) {
                    sparse::BrickKey k{level_, x, y, z};
                    auto r = neighbourhoodRange(store, k);
                    if (!(tf.maxOpacity(r[0], r[1]) > 0)) continue;
                    visible.push_back(k);
                    for (uint32_t pz = z * n; pz < std::min(pageDims[2], (z + 1) * n); ++pz)
                        for (uint32_t py = y * n; py < std::min(pageDims[1], (y + 1) * n); ++py)
                            for (uint32_t px = x * n; px < std::min(pageDims[0], (x + 1) * n); ++px)
                                targets[px + size_t(pageDims[0]) * (py + size_t(pageDims[1]) * pz)] = uint8_t(level_);
                }
        // Top-level bricks covering a visible brick: the stand-ins, loaded first.
        keys.clear();
        if (level_ != topLevel_) {
            std::unordered_set<uint64_t> seen;
            for (const auto& k : visible) {
                const uint32_t d = topLevel_ - level_;
                sparse::BrickKey t{topLevel_, k.x >> d, k.y >> d, k.z >> d};
                if (seen.insert(brickKeyHash(t)).second) keys.push_back(t);
            }
        }
        const uint64_t standIns = keys.size();
        const bool cut = options.residentCut();
        if (cut) {
            // The cut for this view below level_, stand-ins not loaded twice.
            LodRequest rq;
            rq.finestLevel = level_;
            rq.slots = UINT64_MAX;
            rq.tf = tfColour_;
            rq.maxOpacity = tfMaxOpacity_;
            rq.view = options.lodView;
            rq.tolerance = options.lodTolerance;
            selection_ = selectLod(store, rq);
            std::unordered_set<uint64_t> seen;
            for (const auto& k : keys) seen.insert(brickKeyHash(k));
            for (const auto& k : selection_.bricks)
                if (seen.insert(brickKeyHash(k)).second) keys.push_back(k);
            targets = selection_.targets;
        } else if (!options.stream) {
            keys.insert(keys.end(), visible.begin(), visible.end());
        }
        uint64_t wanted = cut ? keys.size() : standIns + visible.size();
        if (options.stream) {
            // Full quality is the cut at the finest level everywhere it shows
            // something (coarse bricks where no finer one is visible included).
            LodRequest rq;
            rq.finestLevel = options.level;
            rq.slots = UINT64_MAX;
            rq.tf = tfColour_;
            rq.maxOpacity = tfMaxOpacity_;
            wanted = standIns + selectLod(store, rq).bricks.size();
        }
        uint64_t atlasBytes = cpu ? hostLeft() : deviceMemory_->available();
        // Each slot's occupancy bits (a device buffer and its host copy, one
        // ledger on a CPU device) come out of what the ledger leaves the
        // atlas; --device-memory bounds the atlas alone.
        atlasBytes = atlasBytes / (slotBytes + (cpu ? 2 : 1) * kOccupancyBytesPerSlot) * slotBytes;
        if (options.budgetBytes) atlasBytes = std::min(atlasBytes, options.budgetBytes);
        if (options.cacheBytesPerVoxel) {
            const uint64_t voxelBytes = encoding_.format == AtlasFormat::U8 ? 1 : 2;
            atlasBytes = uint64_t(double(atlasBytes) / (voxelBytes + options.cacheBytesPerVoxel) * voxelBytes);
        }
        const bool bounded = (cpu && limited) || options.budgetBytes != 0;
        limits.budgetBytes = bounded ? std::max<uint64_t>(atlasBytes, 1) : 0;  // 0: device limits only
        layout = computeLayout(info.brickSize, encoding_.format, wanted, limits);
        // The driver pads the image (rows, slices): under a budget, fewer
        // slots until what it really takes fits.
        for (uint64_t real; bounded && layout.capacity > 0 &&
                            (real = gpu::Image::requiredBytes(ctx, VK_IMAGE_TYPE_3D, atlasFormat, layout.extent())) > limits.budgetBytes;) {
            PoolLimits fewer = limits;
            fewer.budgetBytes = layout.totalBytes() > real - limits.budgetBytes
                                    ? layout.totalBytes() - (real - limits.budgetBytes) : 0;
            if (fewer.budgetBytes == 0) { layout.capacity = 0; break; }
            layout = computeLayout(info.brickSize, encoding_.format, wanted, fewer);
        }
        visible_ = visible.size();
        if (layout.capacity >= wanted) break;
        if (options.stream && layout.capacity >= standIns + 1) break;  // selectLod fits the rest
        std::string msg = "level " + std::to_string(level_) + " needs " + std::to_string(wanted) + " bricks (" +
                          sparse::formatBytes(wanted * layout.slotBytes()) + "), the atlas holds " +
                          std::to_string(layout.capacity) + " (" + sparse::formatBytes(atlasBytes) +
                          " left of the budget, one image of at most " + sparse::formatBytes(limits.maxAllocationBytes) +
                          " and " + std::to_string(limits.maxImageDim) + " voxels per axis)";
        if (level_ + 1 >= info.levels.size() || level_ + 1 >= gpu::kMaxLevels)
            throw BudgetError(store.path() + ": " + msg + "; no coarser level left");
        if (options.log) options.log(msg + "; using level " + std::to_string(level_ + 1));
    }
    need(*deviceMemory_, layout.totalBytes(), "device atlas");
    const uint64_t occupancyBytes = std::max<uint64_t>(layout.capacity, 1) * kOccupancyBytesPerSlot;
    need(*deviceMemory_, occupancyBytes, "slot occupancy");
    need(*memory_, occupancyBytes, "host slot occupancy");

    pool_ = std::make_unique<BrickPool>(layout, pageDims);
    lastUsed_.assign(layout.capacity, 0);
    if (options.stream) {
        // Until the first view: every brick equally important.
        LodRequest rq;
        rq.finestLevel = options.level;
        rq.slots = layout.capacity - keys.size();
        rq.tf = tfColour_;
        rq.maxOpacity = tfMaxOpacity_;
        selection_ = selectLod(store, rq);
        pool_->setTargets(selection_.targets);
        level_ = options.level;
    } else if (options.residentCut()) {
        selection_.limitedByBudget = selection_.limitedByBudget || level_ > options.level;
        pool_->setTargets(std::move(targets));  // the cut's, selected above
    } else {
        selection_.targets = targets;
        selection_.bricksPerLevel.assign(info.levels.size(), 0);
        selection_.regionsPerLevel.assign(info.levels.size(), 0);
        selection_.bricksPerLevel[level_] = visible_;
        for (uint8_t t : targets) if (t == level_) selection_.regionsPerLevel[level_]++;
        selection_.limitedByBudget = level_ > options.level;
        pool_->setTargets(std::move(targets));
    }
    const VkBufferUsageFlags storage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    // A pool with no slot (nothing visible) still binds a one-slot image.
    auto extent = layout.extent();
    extent[2] = std::max(extent[2], layout.slotEdge);
    atlas_ = gpu::Image(ctx, VK_IMAGE_TYPE_3D, atlasFormat, extent, "device atlas");
    // The driver may pad the image (tiling): the ledger holds what it really takes.
    if (atlas_.bytes() > layout.totalBytes()) need(*deviceMemory_, atlas_.bytes() - layout.totalBytes(), "device atlas");
    pageTable_ = gpu::Buffer(ctx, pages * 4, storage, gpu::MemoryUse::Device, "device page table");
    requests_ = gpu::Buffer(ctx, pages * 4, storage | VK_BUFFER_USAGE_TRANSFER_DST_BIT, gpu::MemoryUse::Readback,
                            "device page table");
    occupancy_.assign(occupancyBytes / 4, 0);
    occupancyBuf_ = gpu::Buffer(ctx, occupancyBytes, storage, gpu::MemoryUse::Device, "slot occupancy");
    tfPad_ = (tf.hi - tf.lo) / double(gpu::kTfTableSize - 1) + std::abs(encoding_.scale);
    load(std::move(keys));
    uploadPageTable();
    checkInvariants();
    buildSeconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

DevicePool::~DevicePool() = default;

std::optional<uint32_t> DevicePool::slotFor(const sparse::BrickKey& key, FrameFeedback& fb) {
    if (auto s = pool_->acquire(key)) return s;
    if (!options_.stream) return std::nullopt;
    // Least recently used first among bricks no ray touched in this frame;
    // the top level stands in for everything and stays.
    // Unselected bricks (left from an earlier view) go before selected ones.
    uint32_t victim = UINT32_MAX;
    std::pair<bool, uint64_t> best{true, frame_};
    for (uint32_t s = 0; s < lastUsed_.size(); ++s)
        if (lastUsed_[s] < frame_) {
            auto k = pool_->keyOfSlot(s);
            if (!k || k->level == topLevel_) continue;
            std::pair<bool, uint64_t> rank{isSelected(*k), lastUsed_[s]};
            if (rank < best) { best = rank; victim = s; }
        }
    if (victim == UINT32_MAX) return std::nullopt;
    pool_->release(*pool_->keyOfSlot(victim));
    fb.evicted++;
    totals_.evictions++;
    return pool_->acquire(key);
}

FrameFeedback DevicePool::load(std::vector<sparse::BrickKey> keys) {
    FrameFeedback fb;
    for (const auto& k : keys)
        if (!pool_->slotOf(k)) cache_->prefetch(k);  // loaders read while this thread assembles
    bool changed = false;
    for (size_t i = 0; i < keys.size(); ++i) {
        const sparse::BrickKey k = keys[i];
        if (pool_->slotOf(k)) continue;
        auto s = slotFor(k, fb);
        if (!s) {
            fb.budgetLimited = true;
            break;
        }
        changed = true;
        if (!assembleInto(*s, k)) {
            // Corrupt: its region falls back to the parent level from now on.
            pool_->release(k);
            totals_.corrupt++;
            if (options_.log)
                options_.log("brick " + std::to_string(k.level) + "/" + std::to_string(k.x) + "," + std::to_string(k.y) +
                             "," + std::to_string(k.z) + " is corrupt, rendering its region from level " +
                             std::to_string(std::min(k.level + 1, topLevel_)));
            if (k.level < topLevel_) {
                auto t = pool_->targets();
                sparse::coveredBricks(k, 0, pool_->pageDims()).forEach([&](uint32_t x, uint32_t y, uint32_t z) {
                    uint8_t& e = t[pool_->pageIndex(x, y, z)];
                    if (e == k.level) e = uint8_t(k.level + 1);
                });
                pool_->setTargets(std::move(t));
                if (!options_.stream) keys.push_back({k.level + 1, k.x / 2, k.y / 2, k.z / 2});
            }
            continue;
        }
        lastUsed_[*s] = frame_;
        pool_->refresh(k);
        fb.loaded++;
        totals_.loads++;
    }
    flushUploads();
    if (changed) uploadPageTable();
#ifndef NDEBUG
    if (changed) checkInvariants();
#endif
    return fb;
}

void DevicePool::uploadPageTable() {
    pageTable_.upload(std::as_bytes(std::span(pool_->pageTable())));
    occupancyBuf_.upload(std::as_bytes(std::span(occupancy_)));
}

void DevicePool::markOccupancy(uint32_t slot) {
    // Sub-block j along an axis holds the trilinear cells whose low texel is
    // in [j S, (j + 1) S) (S = B / N; the last also the cell at B), so its
    // samples read texels [j S, (j + 1) S], the last [(N - 1) S, B + 1]: a
    // sample there takes a value within their range, and where the transfer
    // function's table is 0 over that range (padded by a table cell and a
    // code step) its opacity is exactly 0.
    constexpr uint32_t N = kSubBlocks;
    const uint32_t E = pool_->layout().slotEdge, B = E - 2, S = B / N;
    const bool u8 = encoding_.format == AtlasFormat::U8;
    const auto* bytes = reinterpret_cast<const unsigned char*>(assembled_.data());
    auto code = [&](uint32_t x, uint32_t y, uint32_t z) {
        const size_t i = x + size_t(E) * (y + size_t(E) * z);
        return u8 ? uint32_t(bytes[i]) : uint32_t(bytes[2 * i]) | uint32_t(bytes[2 * i + 1]) << 8;
    };
    uint32_t* bits = occupancy_.data() + size_t(slot) * kOccupancyWords;
    std::fill(bits, bits + kOccupancyWords, 0u);
    for (uint32_t bz = 0; bz < N; ++bz)
        for (uint32_t by = 0; by < N; ++by)
            for (uint32_t bx = 0; bx < N; ++bx) {
                const uint32_t b[3] = {bx, by, bz};
                uint32_t lo[3], hi[3];
                for (int a = 0; a < 3; ++a) {
                    lo[a] = b[a] * S;
                    hi[a] = b[a] == N - 1 ? B + 1 : (b[a] + 1) * S;
                }
                uint32_t mn = UINT32_MAX, mx = 0;
                for (uint32_t z = lo[2]; z <= hi[2]; ++z)
                    for (uint32_t y = lo[1]; y <= hi[1]; ++y)
                        for (uint32_t x = lo[0]; x <= hi[0]; ++x) {
                            const uint32_t c = code(x, y, z);
                            mn = std::min(mn, c);
                            mx = std::max(mx, c);
                        }
                const double va = encoding_.decode(mn), vb = encoding_.decode(mx);
                if (!options_.subBlockSkip || tfMaxOpacity_(std::min(va, vb) - tfPad_, std::max(va, vb) + tfPad_) > 0) {
                    const uint32_t bit = bx + N * (by + N * bz);
                    bits[bit / 32] |= 1u << (bit % 32);
                }
            }
}

bool DevicePool::texelRead(uint32_t slot, const std::array<uint32_t, 3>& u, uint32_t spacing) const {
    constexpr uint32_t N = kSubBlocks;
    const uint32_t B = pool_->layout().brickSize, S = B / N;
    uint32_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
        if (spacing == 1) {
            hi[a] = std::min(u[a] / S, N - 1);
            lo[a] = hi[a] - (u[a] % S == 0 && u[a] > 0 && u[a] <= (N - 1) * S ? 1 : 0);
        } else {
            // The atlas cells whose samples read coarse texel u (header).
            const int64_t s = spacing, j = u[a];
            const int64_t cLo = std::clamp<int64_t>(s / 2 + s * (j - 2) - 1, 0, B);
            const int64_t cHi = std::clamp<int64_t>(s / 2 + s * j + 1, 0, B);
            lo[a] = std::min(uint32_t(cLo) / S, N - 1);
            hi[a] = std::min(uint32_t(cHi) / S, N - 1);
        }
    }
    const uint32_t* bits = occupancy_.data() + size_t(slot) * kOccupancyWords;
    for (uint32_t z = lo[2]; z <= hi[2]; ++z)
        for (uint32_t y = lo[1]; y <= hi[1]; ++y)
            for (uint32_t x = lo[0]; x <= hi[0]; ++x) {
                const uint32_t bit = x + N * (y + N * z);
                if ((bits[bit / 32] >> (bit % 32)) & 1u) return true;
            }
    return false;
}

bool DevicePool::assembleInto(uint32_t slot, const sparse::BrickKey& key) {
    if (!assembler_->assemble(key, assembled_)) return false;
    markOccupancy(slot);
    if (pendingCopies_.size() == stagingSlots_) flushUploads();
    const uint64_t offset = pendingCopies_.size() * assembled_.size() * 4;
    staging_.upload(std::as_bytes(std::span(assembled_)), offset);
    const auto addr = pool_->address(slot);
    const uint32_t E = pool_->layout().slotEdge;
    VkBufferImageCopy region{};
    region.bufferOffset = offset;
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageOffset = {int32_t(addr.x), int32_t(addr.y), int32_t(addr.z)};
    region.imageExtent = {E, E, E};
    pendingCopies_.push_back(region);
    return true;
}

void DevicePool::flushUploads() {
    if (pendingCopies_.empty()) return;
    ctx_.submitAndWait([&](VkCommandBuffer cb) { atlas_.copy(cb, staging_, pendingCopies_); });
    pendingCopies_.clear();
}

bool DevicePool::isSelected(const sparse::BrickKey& key) const {
    const auto& t = pool_->targets();
    return sparse::coveredBricks(key, 0, pool_->pageDims()).any([&](uint32_t x, uint32_t y, uint32_t z) {
        return t[pool_->pageIndex(x, y, z)] == key.level;
    });
}

void DevicePool::select(const LodView& view, double lodTolerance) {
    if (!options_.stream) return;
    LodRequest rq;
    rq.finestLevel = options_.level;
    uint64_t standIns = 0;
    for (uint32_t s = 0; s < lastUsed_.size(); ++s)
        if (auto k = pool_->keyOfSlot(s); k && k->level == topLevel_) standIns++;
    rq.slots = pool_->layout().capacity - std::max<uint64_t>(standIns, 1);
    rq.tf = tfColour_;
    rq.maxOpacity = tfMaxOpacity_;
    rq.view = view;
    rq.tolerance = lodTolerance;
    selection_ = selectLod(store_, rq);
    pool_->setTargets(selection_.targets);
    // level(): the finest level the selection renders from.
    for (level_ = 0; level_ + 1 < selection_.regionsPerLevel.size() && !selection_.regionsPerLevel[level_];) ++level_;
    pageTable_.upload(std::as_bytes(std::span(pool_->pageTable())));
#ifndef NDEBUG
    checkInvariants();
#endif
}

FrameFeedback DevicePool::service() {
    const auto& page = pool_->pageTable();
    std::vector<uint32_t> req(page.size());
    requests_.download(std::as_writable_bytes(std::span(req)));
    FrameFeedback fb0;
    std::vector<sparse::BrickKey> wanted;
    std::unordered_set<uint64_t> seen;
    for (size_t i = 0; i < req.size(); ++i) {
        if (!req[i]) continue;
        const uint32_t e = page[i];
        if (!(e & gpu::kPageVisibleBit)) continue;
        fb0.touched++;
        if (uint32_t s = e & gpu::kPageSlotMask) lastUsed_[s - 1] = frame_;
        if (e & gpu::kPageRefineBit) {
            auto k = pool_->targetKey(i);
            if (!cache_->isCorrupt(k) && seen.insert(brickKeyHash(k)).second) wanted.push_back(k);
        } else {
            fb0.satisfied++;
        }
    }
    fb0.wanted = wanted.size();
    // z, y, x order: neighbouring bricks share chunks and host-cache neighbours.
    std::sort(wanted.begin(), wanted.end(), [](const sparse::BrickKey& a, const sparse::BrickKey& b) {
        return std::tie(a.level, a.z, a.y, a.x) < std::tie(b.level, b.z, b.y, b.x);
    });
    if (options_.maxLoadsPerFrame && wanted.size() > options_.maxLoadsPerFrame) wanted.resize(options_.maxLoadsPerFrame);
    FrameFeedback fb = options_.stream ? load(std::move(wanted)) : FrameFeedback{};
    fb.touched = fb0.touched;
    fb.satisfied = fb0.satisfied;
    fb.wanted = fb0.wanted;
    totals_.touched += fb.touched;
    totals_.satisfied += fb.satisfied;
    ++frame_;
    return fb;
}

uint64_t DevicePool::deviceBytes() const {
    return pageTable_.size() + requests_.size() + atlas_.bytes();
}

void DevicePool::checkInvariants() const {
    pool_->checkInvariants();
    cache_->checkInvariants();
}

std::string DevicePool::dumpJson() const {
    std::ostringstream o;
    const auto rc = store_.cacheStats();
    o << "{\"level\":" << level_ << ",\"streaming\":" << (options_.stream ? "true" : "false")
      << ",\"pool\":" << pool_->dumpJson() << ",\"hostCache\":" << cache_->dumpJson()
      << ",\"readerCache\":{\"limitBytes\":" << rc.limitBytes << ",\"bytes\":" << rc.bytes << ",\"peakBytes\":"
      << rc.peakBytes << ",\"chunksOpened\":" << rc.chunksOpened << ",\"chunksDropped\":" << rc.chunksDropped
      << ",\"bytesRead\":" << rc.bytesRead << "},\"ledger\":{\"limit\":" << memory_->limit() << ",\"used\":"
      << memory_->used() << ",\"peak\":" << memory_->peak() << ",\"owners\":{";
    bool first = true;
    for (const auto& [name, bytes] : memory_->byOwner()) {
        o << (first ? "" : ",") << "\"" << name << "\":" << bytes;
        first = false;
    }
    o << "}}}";
    return o.str();
}

}  // namespace svi::streaming
