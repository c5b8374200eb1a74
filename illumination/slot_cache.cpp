#include "illumination/slot_cache.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numbers>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "illumination/cache_file.h"
#include "shaders/shared/frame_params.h"
#include "sparse/errors.h"
#include "sparse/store.h"
#include "sparse/types.h"
#include "streaming/atlas_format.h"
#include "streaming/brick_pool.h"
#include "streaming/host_cache.h"

namespace svi::illumination {

namespace {
constexpr uint64_t kMaxBatchBytes = 4u << 20;  // output of one batch, like the pool's upload staging
}  // namespace

uint32_t SlotCacheFormat::channels() const { return format == VK_FORMAT_R16_UNORM ? layers : 4 * layers; }

uint32_t SlotCacheFormat::texelBytes() const {
    switch (format) {
    case VK_FORMAT_R16_UNORM: return 2;
    case VK_FORMAT_R8G8B8A8_SNORM: return 4;
    default: return 8;  // R16G16B16A16_SNORM or _UNORM
    }
}

double SlotCacheFormat::bytesPerSlotVoxel(uint32_t brickSize) const {
    const double ratio = double(brickSize / spacing + 2) / (brickSize + 2);  // texels per slot voxel, along an axis
    return double(layers) * texelBytes() * ratio * ratio * ratio;
}

std::vector<uint32_t> progressiveDirections(uint32_t n) {
    std::vector<uint32_t> counts{n};
    if (n < 4) return counts;
    // A quarter at least once; then on while the next count keeps 4 or more.
    do counts.push_back(counts.back() / 4);
    while (counts.back() / 4 >= 4);
    std::reverse(counts.begin(), counts.end());
    return counts;
}

std::vector<glm::dvec3> fibonacciDirections(uint32_t n) {
    std::vector<glm::dvec3> d(n);
    const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
    for (uint32_t i = 0; i < n; ++i) {
        const double z = 1 - (2 * (i + 0.5)) / n, r = std::sqrt(std::max(0.0, 1 - z * z)), phi = golden * i;
        d[i] = {r * std::cos(phi), r * std::sin(phi), z};
    }
    return d;
}

std::vector<gpu::BindingSpec> slotPassBindings(std::vector<gpu::BindingSpec> own) {
    std::vector<gpu::BindingSpec> b = {{0, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER},         {1, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                                       {2, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER}, {6, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                                       {7, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},         {8, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER},
                                       {11, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},        {13, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER}};
    b.insert(b.end(), own.begin(), own.end());
    return b;
}

gpu::vec4 toIndex(const gpu::FrameParams& f, const glm::dvec3& w) {
    auto row = [&](const gpu::vec4& r) { return float(r.x * w.x + r.y * w.y + r.z * w.z); };
    return {row(f.worldToIndex[0]), row(f.worldToIndex[1]), row(f.worldToIndex[2]), 0};
}

gpu::vec4 toIndexPosition(const gpu::FrameParams& f, const glm::dvec3& p) {
    auto row = [&](const gpu::vec4& r) { return float(r.x * p.x + r.y * p.y + r.z * p.z + r.w); };
    return {row(f.worldToIndex[0]), row(f.worldToIndex[1]), row(f.worldToIndex[2]), 1};
}

std::vector<uint32_t> slotPassSpecialization(const VolumeOnDevice& v, bool rgba, bool readOnly, bool unorm,
                                             uint32_t spacing) {
    return {passBlends(v) ? 1u : 0u, rgba ? 1u : 0u, readOnly ? 1u : 0u, unorm ? 1u : 0u, spacing};
}

bool passBlends(const VolumeOnDevice& v) {
    // The pass samples like the ray caster: with the blend code where the
    // pool streams or has level seams (render/renderer.cpp, the same test).
    return v.streaming || v.pool->blendEntries() > 0;
}

void refusePastLoopLimit(const VolumeOnDevice& v, uint64_t texels, uint64_t directions, uint64_t steps, bool blended,
                         const std::string& option, const std::string& remedy) {
    const uint64_t limit = v.ctx->loopLimit();
    if (!limit) return;
    // Each ray's loop and its last, uncounted iteration; the blend's 7 per
    // step; the rest of the pass's loops (texelRead's few) in the 64.
    const uint64_t perStep = blended && passBlends(v) ? 8 : 1;
    const uint64_t loops = texels * directions * (steps * perStep + 2) + 64;
    if (loops > limit)
        throw InputError("", option,
                         std::to_string(directions) + " directions of " + std::to_string(steps) + " steps take " +
                             std::to_string(loops) + " loop iterations per invocation of the cache pass, past this device's " +
                             std::to_string(limit) + " (lavapipe ends a shader's loops there): fewer directions or " + remedy);
}

namespace {
struct DenseBlock {  // DenseBlock of shaders/dense_source.glsl (std140)
    int32_t origin[4];
    uint32_t sizes[4];
};
}  // namespace

uint64_t DenseNeighbourhood::bytes(uint32_t B, uint32_t halo, uint32_t bytesPerVoxel) {
    // The image (slot_cache.h), the staging buffer and the host's codes.
    const uint64_t E = B + 2 * halo, row = (E * bytesPerVoxel + 63) / 64 * 64;
    return row * ((E + 3) / 4 * 4) * E + 2 * E * E * E * bytesPerVoxel + sizeof(DenseBlock);
}

DenseNeighbourhood::DenseNeighbourhood(const VolumeOnDevice& v, uint32_t halo, const std::string& owner)
    : v_(v), halo_(halo), edge_(v.volume->volumeDims.w + 2 * halo) {
    const uint32_t bpv = v.encoding->bytesPerVoxel();
    const VkFormat format = v.encoding->format == streaming::AtlasFormat::U8 ? VK_FORMAT_R8_UNORM : VK_FORMAT_R16_UNORM;
    const uint64_t voxelBytes = uint64_t(edge_) * edge_ * edge_ * bpv;
    const uint64_t need = gpu::Image::requiredBytes(*v.ctx, VK_IMAGE_TYPE_3D, format, {edge_, edge_, edge_}) +
                          2 * voxelBytes + sizeof(DenseBlock);
    held_ = v.memory->reserve(need, owner);
    if (!held_)
        throw streaming::BudgetError(owner + " needs " + sparse::formatBytes(need) + ", the budget has " +
                                     sparse::formatBytes(v.memory->available()) + " left");
    image_ = gpu::Image(*v.ctx, VK_IMAGE_TYPE_3D, format, {edge_, edge_, edge_}, owner);
    const uint64_t voxels = uint64_t(edge_) * edge_ * edge_;
    staging_ = gpu::Buffer(*v.ctx, voxels * bpv, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, gpu::MemoryUse::Readback, owner);
    block_ = gpu::Buffer(*v.ctx, sizeof(DenseBlock), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device, owner);
    codes_.resize(voxels * bpv);
}

void DenseNeighbourhood::set(const streaming::Neighbourhood& n) {
    const auto values = n.voxels();
    if (v_.encoding->format == streaming::AtlasFormat::U8) {
        for (size_t i = 0; i < values.size(); ++i) codes_[i] = std::byte(v_.encoding->encode(values[i]));
    } else {
        for (size_t i = 0; i < values.size(); ++i) {
            const uint32_t c = v_.encoding->encode(values[i]);
            codes_[2 * i] = std::byte(c & 0xFF);
            codes_[2 * i + 1] = std::byte(c >> 8);
        }
    }
    staging_.upload(codes_);
    const int32_t B = int32_t(v_.volume->volumeDims.w);
    const sparse::BrickKey& k = n.key();
    const DenseBlock block{{int32_t(k.x) * B, int32_t(k.y) * B, int32_t(k.z) * B, int32_t(k.level)},
                           {uint32_t(B), halo_, 0, 0}};
    block_.upload(std::as_bytes(std::span(&block, 1)));
}

void DenseNeighbourhood::record(VkCommandBuffer cb) const {
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {edge_, edge_, edge_};
    image_.copy(cb, staging_, std::span(&region, 1));
}

void DenseNeighbourhood::bind(gpu::ComputePipeline& pipe) const {
    pipe.bind(21, image_);
    pipe.bind(25, block_);
}

gpu::ComputePipeline& aoUpdatePass(const VolumeOnDevice& v, const FarField* far, bool rgba, bool readOnly,
                                   uint32_t spacing, bool dense) {
    std::vector<gpu::BindingSpec> own = {{10, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER}, {12, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER}};
    if (far) own.push_back({14, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER});
    if (dense)
        own.insert(own.end(), {{21, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER}, {25, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER}});
    const std::string module = std::string(far ? "ao_update_far" : "ao_update") + (dense ? "_dense" : "");
    gpu::ComputePipeline& pipe = v.pipelines->get(*v.ctx, module, slotPassBindings(own),
                                                  slotPassSpecialization(v, rgba, readOnly, false, spacing));
    if (far) pipe.bind(14, far->image());
    return pipe;
}

void FarField::fit(const VolumeOnDevice& v, uint32_t level) {
    if (store_ == v.store && level_ == level) return;
    const auto& info = v.store->info();
    const auto encoding = streaming::chooseEncoding(info);
    const VkFormat format = encoding.format == streaming::AtlasFormat::U8 ? VK_FORMAT_R8_UNORM : VK_FORMAT_R16_UNORM;
    // What it held goes first; store and level are set once the new one is
    // there, so a refused level leaves the far field empty, not half-made.
    image_ = gpu::Image();
    reservation_.reset();
    store_ = nullptr;
    level_ = 0;
    if (level == 0) {
        store_ = v.store;
        return;
    }
    const std::string owner = "lao far field";
    const sparse::Dims d = info.levels.at(level).dims;
    const std::array<uint32_t, 3> extent{uint32_t(d[0] + 1), uint32_t(d[1] + 1), uint32_t(d[2] + 1)};
    const uint64_t imageBytes = gpu::Image::requiredBytes(*v.ctx, VK_IMAGE_TYPE_3D, format, extent);
    const uint32_t codeBytes = encoding.bytesPerVoxel();
    const uint64_t stagingBytes = uint64_t(extent[0]) * extent[1] * extent[2] * codeBytes;
    // One z-slab of source voxels and one output row at a time on the host.
    const uint64_t slab = std::min<uint64_t>(d[2], info.brickSize);
    const uint64_t hostBytes = d[0] * d[1] * slab * sparse::bytesOf(info.type) + extent[0] * codeBytes;
    const auto refuse = [&](uint64_t bytes, const char* what) {
        return streaming::BudgetError("the " + owner + " (level " + std::to_string(level) + ") needs " +
                                      sparse::formatBytes(bytes) + what + ", the budget has " +
                                      sparse::formatBytes(v.memory->available()) + " left: use a coarser --ao-far-level");
    };
    auto held = v.memory->reserve(imageBytes, owner);
    if (!held) throw refuse(imageBytes, "");
    {
        auto build = v.memory->reserve(stagingBytes + hostBytes, owner);
        if (!build) throw refuse(stagingBytes + hostBytes, " more to build it");
        gpu::Buffer staging(*v.ctx, stagingBytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, gpu::MemoryUse::Readback, owner);
        std::vector<std::byte> voxels, row(extent[0] * codeBytes);
        for (uint64_t z0 = 0; z0 < d[2]; z0 += slab) {
            const sparse::Region region{level, {0, 0, z0}, {d[0], d[1], std::min(slab, d[2] - z0)}};
            voxels.resize(sparse::voxelCount(region.size) * sparse::bytesOf(info.type));
            sparse::readRegion(*v.store, region, voxels);
            // Output slice z holds source slice min(z, last): the last slab also writes the repeated one.
            const uint64_t zEnd = z0 + region.size[2] == d[2] ? d[2] + 1 : z0 + region.size[2];
            for (uint64_t z = z0; z < zEnd; ++z)
                for (uint64_t y = 0; y <= d[1]; ++y) {
                    const uint64_t first = ((std::min(z, d[2] - 1) - z0) * d[1] + std::min(y, d[1] - 1)) * d[0];
                    for (uint64_t x = 0; x <= d[0]; ++x) {
                        const uint32_t q = encoding.encode(sparse::valueAt(info.type, voxels.data(), first + std::min(x, d[0] - 1)));
                        if (codeBytes == 1) row[x] = std::byte(q);
                        else std::memcpy(&row[2 * x], &q, 2);  // little-endian (the atlas's words are too)
                    }
                    staging.upload(row, ((z * extent[1]) + y) * extent[0] * codeBytes);
                }
        }
        image_ = gpu::Image(*v.ctx, VK_IMAGE_TYPE_3D, format, extent, owner);
        VkBufferImageCopy copy{};
        copy.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
        copy.imageExtent = {extent[0], extent[1], extent[2]};
        v.ctx->submitAndWait([&](VkCommandBuffer cb) { image_.copy(cb, staging, std::span(&copy, 1)); });
    }
    reservation_ = std::move(held);
    store_ = v.store;
    level_ = level;
}

void SlotCache::setFormat(const SlotCacheFormat& f) {
    if (f == format_) return;
    format_ = f;
    images_.clear();
    reservation_.reset();
    computed_.clear();
    kept_.clear();
}

uint32_t SlotCache::texelEdge(const streaming::BrickPool& pool) const {
    return pool.layout().brickSize / format_.spacing + 2;
}

void SlotCache::fit(const VolumeOnDevice& v) {
    streaming_ = v.streaming;
    const uint32_t slotEdge = v.pool->layout().slotEdge, edge = texelEdge(*v.pool);
    const auto atlas = v.atlas->extent();
    const std::array<uint32_t, 3> extent{atlas[0] / slotEdge * edge, atlas[1] / slotEdge * edge, atlas[2] / slotEdge * edge};
    if (!images_.empty() && images_[0].extent() == extent && computed_.size() == v.pool->layout().capacity) return;
    images_.clear();
    reservation_.reset();
    const uint64_t bytes = format_.layers * gpu::Image::requiredBytes(*v.ctx, VK_IMAGE_TYPE_3D, format_.format, extent);
    reservation_ = v.memory->reserve(bytes, owner_);
    if (!reservation_)
        throw streaming::BudgetError("the " + owner_ + " needs " + sparse::formatBytes(bytes) + ", the budget has " +
                                     sparse::formatBytes(v.memory->available()) + " left");
    for (uint32_t l = 0; l < format_.layers; ++l) images_.emplace_back(*v.ctx, VK_IMAGE_TYPE_3D, format_.format, extent, owner_);
    computed_.assign(v.pool->layout().capacity, std::nullopt);
    neighbours_.assign(computed_.size(), 0);
    kept_.clear();
}

uint64_t SlotCache::bytes() const {
    uint64_t b = 0;
    for (const auto& i : images_) b += i.bytes();
    return b;
}

void SlotCache::invalidate() {
    computed_.assign(computed_.size(), std::nullopt);
    kept_.clear();
}

std::vector<uint32_t> SlotCache::stale(const streaming::BrickPool& pool) const {
    std::vector<uint32_t> todo;
    for (uint32_t s = 0; s < computed_.size(); ++s) {
        auto key = pool.keyOfSlot(s);
        if (key && !(computed_[s] && *computed_[s] == *key && neighbours_[s] == neighbourhood(pool, *key)))
            todo.push_back(s);
    }
    return todo;
}

uint64_t SlotCache::neighbourhood(const streaming::BrickPool& pool, const sparse::BrickKey& key) const {
    // A resident pool's page table is fixed once built (a new one is a new
    // fit): only a streaming pool's neighbours change, so only there is
    // the hash worth its cost in every frame's stale().
    if (!streaming_ || (reach_[0] == 0 && reach_[1] == 0)) return 0;
    const auto& dims = pool.pageDims();
    const int64_t B = pool.layout().brickSize, span = int64_t(1) << key.level;
    const int64_t k = (int64_t(reach_[0]) + int64_t(reach_[1]) * span + B - 1) / B;  // pages
    const int64_t at[3] = {key.x, key.y, key.z};
    int64_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::max<int64_t>(0, at[a] * span - k);
        hi[a] = std::min<int64_t>(int64_t(dims[a]) - 1, (at[a] + 1) * span - 1 + k);
    }
    const auto& page = pool.pageTable();
    uint64_t h = 1469598103934665603ull;  // FNV-1a over the entries
    for (int64_t z = lo[2]; z <= hi[2]; ++z)
        for (int64_t y = lo[1]; y <= hi[1]; ++y)
            for (int64_t x = lo[0]; x <= hi[0]; ++x) {
                h ^= page[pool.pageIndex(uint32_t(x), uint32_t(y), uint32_t(z))];
                h *= 1099511628211ull;
            }
    return h;
}

void SlotCache::markComputed(const streaming::BrickPool& pool, uint32_t slot) {
    computed_[slot] = pool.keyOfSlot(slot);
    neighbours_[slot] = computed_[slot] ? neighbourhood(pool, *computed_[slot]) : 0;
}

std::string SlotCache::fileKey(const VolumeOnDevice& v, const std::string& key) const {
    static const char* names[] = {"R16_UNORM", "R8G8B8A8_SNORM", "R16G16B16A16_SNORM", "R16G16B16A16_UNORM"};
    const char* format = format_.format == VK_FORMAT_R16_UNORM           ? names[0]
                         : format_.format == VK_FORMAT_R8G8B8A8_SNORM     ? names[1]
                         : format_.format == VK_FORMAT_R16G16B16A16_UNORM ? names[3]
                                                                      : names[2];
    return key + "; " + v.volumeKey + "; texels " + format + " x" + std::to_string(format_.layers) + ", spacing " +
           std::to_string(format_.spacing) + ", edge " + std::to_string(texelEdge(*v.pool));
}

uint32_t SlotCache::batchSlots(const VolumeOnDevice& v, uint64_t slotWords, size_t count, bool hostCopy) const {
    // Fewer slots a batch where the ledger has less left, down to one (the
    // batches take longer, the budget holds); the pass parameters' share of
    // it stays free for them (gpu::kPassParameterBytes).
    const uint64_t perSlot = slotWords * 4 * (hostCopy ? 2 : 1) + 16,
                   fixed = sizeof(gpu::FrameParams) + gpu::kPassParameterBytes;
    const uint64_t left = v.memory->available(), fits = left > fixed ? (left - fixed) / perSlot : 0;
    return uint32_t(std::clamp<uint64_t>(std::min(kMaxBatchBytes / (slotWords * 4), fits), 1, count));
}

std::vector<std::vector<VkBufferImageCopy>> SlotCache::regions(const streaming::BrickPool& pool,
                                                               std::span<const uint32_t> slots, uint64_t slotWords) const {
    const uint32_t slotEdge = pool.layout().slotEdge, edge = texelEdge(pool);
    const uint64_t layerWords = slotWords / format_.layers;
    std::vector<std::vector<VkBufferImageCopy>> copies(format_.layers, std::vector<VkBufferImageCopy>(slots.size()));
    for (uint32_t b = 0; b < slots.size(); ++b) {
        const streaming::SlotAddress at = pool.address(slots[b]);
        for (uint32_t l = 0; l < format_.layers; ++l) {
            VkBufferImageCopy& c = copies[l][b];
            c.bufferOffset = (b * slotWords + l * layerWords) * 4;
            c.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
            c.imageOffset = {int32_t(at.x / slotEdge * edge), int32_t(at.y / slotEdge * edge), int32_t(at.z / slotEdge * edge)};
            c.imageExtent = {edge, edge, edge};
        }
    }
    return copies;
}

std::vector<uint32_t> SlotCache::load(const VolumeOnDevice& v, std::span<const uint32_t> todo, const std::string& key,
                                      bool keepValues) {
    if (!v.cacheFile || key.empty() || todo.empty()) return {todo.begin(), todo.end()};
    const streaming::BrickPool& pool = *v.pool;
    const uint32_t edge = texelEdge(pool);
    const uint64_t slotWords = uint64_t(edge) * edge * edge * format_.texelBytes() / 4 * format_.layers;
    const std::string fk = fileKey(v, key);
    std::vector<uint32_t> found, rest;
    for (uint32_t slot : todo)
        (v.cacheFile->holds(owner_, v.storeDigest, fk, *pool.keyOfSlot(slot), slotWords) ? found : rest).push_back(slot);
    if (found.empty()) return rest;
    // The batch's words on the host and in the buffer copied into the image, both in the ledger.
    const uint32_t n = batchSlots(v, slotWords, found.size(), true);
    const uint64_t bytes = slotWords * 4 * n;
    const std::string stagingOwner = owner_ + " update staging";
    auto staging = v.memory->reserve(2 * bytes, stagingOwner);
    if (!staging)
        throw streaming::BudgetError("loading the " + owner_ + " needs " + sparse::formatBytes(2 * bytes) +
                                     ", the budget has " + sparse::formatBytes(v.memory->available()) + " left");
    gpu::Buffer upload(*v.ctx, bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, gpu::MemoryUse::Device, stagingOwner);
    std::vector<uint32_t> words(slotWords * n);
    for (size_t first = 0; first < found.size(); first += n) {
        const auto batch = std::span(found).subspan(first, std::min<size_t>(n, found.size() - first));
        for (uint32_t b = 0; b < batch.size(); ++b)
            v.cacheFile->find(owner_, v.storeDigest, fk, *pool.keyOfSlot(batch[b]),
                              std::span(words).subspan(b * slotWords, slotWords));
        upload.upload(std::as_bytes(std::span(words).first(batch.size() * slotWords)));
        const auto copies = regions(pool, batch, slotWords);
        v.ctx->submitAndWait([&](VkCommandBuffer cb) {
            for (uint32_t l = 0; l < format_.layers; ++l) images_[l].copy(cb, upload, copies[l]);
        });
        for (uint32_t b = 0; b < batch.size(); ++b) {
            markComputed(pool, batch[b]);
            if (keepValues) kept_[batch[b]].assign(words.begin() + b * slotWords, words.begin() + (b + 1) * slotWords);
        }
        loaded_ += batch.size();
    }
    return rest;
}

double SlotCache::compute(const VolumeOnDevice& v, gpu::ComputePipeline& pipe, std::span<const uint32_t> slots,
                          bool keepValues, const std::string& key) {
    if (slots.empty()) return 0;
    const auto t0 = std::chrono::steady_clock::now();
    const streaming::BrickPool& pool = *v.pool;
    const uint32_t edge = texelEdge(pool);
    const uint64_t layerWords = uint64_t(edge) * edge * edge * format_.texelBytes() / 4;
    const uint64_t slotWords = layerWords * format_.layers;
    // One invocation per output word of R16 (two texels), else per texel (all its layers).
    const uint64_t texels = uint64_t(edge) * edge * edge;
    const uint64_t invocations = format_.format == VK_FORMAT_R16_UNORM ? texels / 2 : texels;
    const bool persist = v.cacheFile && !key.empty();
    // With a cache file (or kept values) each batch's words come back to the host too.
    const bool hostCopy = persist || keepValues;
    const uint32_t batchSlots = this->batchSlots(v, slotWords, slots.size(), hostCopy);
    const std::string fk = persist ? fileKey(v, key) : std::string();
    const VkBufferUsageFlags ssbo = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    const uint64_t outBytes = slotWords * 4 * batchSlots;
    // The pass's buffers live for this call only; the ledger holds them meanwhile.
    auto staging = v.memory->reserve(sizeof(gpu::FrameParams) + batchSlots * 16 + outBytes * (hostCopy ? 2 : 1),
                                     owner_ + " update staging");
    if (!staging)
        throw streaming::BudgetError("the " + owner_ + " update needs " + sparse::formatBytes(outBytes) +
                                     ", the budget has " + sparse::formatBytes(v.memory->available()) + " left");
    const std::string stagingOwner = owner_ + " update staging";
    gpu::Buffer frame(*v.ctx, sizeof(gpu::FrameParams), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device,
                      stagingOwner);
    frame.upload(std::as_bytes(std::span(v.volume, 1)));
    gpu::Buffer batchBuf(*v.ctx, batchSlots * sizeof(gpu::uvec4), ssbo, gpu::MemoryUse::Device, stagingOwner);
    gpu::Buffer out(*v.ctx, outBytes, ssbo | VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                    hostCopy ? gpu::MemoryUse::Readback : gpu::MemoryUse::Device, stagingOwner);
    if (!keepValues) kept_.clear();
    pipe.bind(0, frame);
    pipe.bind(1, *v.pageTable);
    pipe.bind(2, *v.tfTable);
    pipe.bind(6, *v.requests);
    pipe.bind(7, *v.occupancy);
    pipe.bind(8, *v.atlas);
    pipe.bind(11, batchBuf);
    pipe.bind(13, out);
    std::vector<uint32_t> words;
    for (size_t first = 0; first < slots.size(); first += batchSlots) {
        const auto part = slots.subspan(first, std::min<size_t>(batchSlots, slots.size() - first));
        const uint32_t n = uint32_t(part.size());
        std::vector<gpu::uvec4> batch(n);
        for (uint32_t b = 0; b < n; ++b) {
            const sparse::BrickKey k = *pool.keyOfSlot(part[b]);
            batch[b] = {part[b], k.level, k.x, k.y | (k.z << 16)};
        }
        const auto copies = regions(pool, part, slotWords);
        batchBuf.upload(std::as_bytes(std::span(batch)));
        v.ctx->submitAndWait([&](VkCommandBuffer cb) {
            pipe.dispatch(cb, uint32_t((invocations + 63) / 64), n, 1);
            VkMemoryBarrier written{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, VK_ACCESS_SHADER_WRITE_BIT,
                                    VK_ACCESS_TRANSFER_READ_BIT};
            vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &written,
                                 0, nullptr, 0, nullptr);
            for (uint32_t l = 0; l < format_.layers; ++l) images_[l].copy(cb, out, copies[l]);
        });
        if (hostCopy) {
            words.resize(slotWords * n);
            out.download(std::as_writable_bytes(std::span(words)));
        }
        for (uint32_t b = 0; b < n; ++b) {
            const uint32_t slot = part[b];
            markComputed(pool, slot);
            if (!hostCopy) continue;
            const auto w = std::span(words).subspan(b * slotWords, slotWords);
            if (persist) v.cacheFile->add(owner_, v.storeDigest, fk, *computed_[slot], w);
            if (keepValues) kept_[slot].assign(w.begin(), w.end());
        }
        computedCount_ += n;
    }
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

uint64_t SlotCache::bricks() const {
    return uint64_t(std::count_if(computed_.begin(), computed_.end(), [](const auto& k) { return k.has_value(); }));
}

std::vector<float> SlotCache::values(uint32_t slot) const {
    auto it = kept_.find(slot);
    if (it == kept_.end()) return {};
    const std::vector<uint32_t>& w = it->second;
    const uint32_t C = format_.channels(), perLayer = C / format_.layers;
    const size_t texels = w.size() * 4 / format_.texelBytes() / format_.layers;
    std::vector<float> v(texels * C);
    for (uint32_t l = 0; l < format_.layers; ++l) {
        const uint32_t* layer = w.data() + l * (w.size() / format_.layers);
        for (size_t t = 0; t < texels; ++t)
            for (uint32_t c = 0; c < perLayer; ++c) {
                float x;
                if (format_.format == VK_FORMAT_R16_UNORM) {
                    x = float((layer[t / 2] >> (16 * (t % 2))) & 0xFFFFu) / 65535.0f;  // one channel
                } else if (format_.format == VK_FORMAT_R8G8B8A8_SNORM) {
                    x = std::max(float(int8_t(layer[t] >> (8 * c))) / 127.0f, -1.0f);
                } else if (format_.format == VK_FORMAT_R16G16B16A16_UNORM) {
                    x = float((layer[t * 2 + c / 2] >> (16 * (c % 2))) & 0xFFFFu) / 65535.0f;
                } else {
                    x = std::max(float(int16_t(layer[t * 2 + c / 2] >> (16 * (c % 2)))) / 32767.0f, -1.0f);
                }
                v[t * C + l * perLayer + c] = x;
            }
    }
    return v;
}

}  // namespace svi::illumination
