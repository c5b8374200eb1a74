// lao: local ambient occlusion (Hernell, Ljung, Ynnerman, VG 2007 / TVCG
// 2010; survey eq. 11-12). The whole technique: its cache, its update pass
// (shaders/ao_update.comp) and its shading (shaders/techniques/lao.glsl).
//
//   A(x) = 1/N sum_i 1/(R - a) int_a^R T(x + a w_i, x + s w_i) ds   (volumetric, g_A = 1/(R - a))
//   A(x) = 1/N sum_i T(x + a w_i, x + R w_i)                         (Dirac: light at the boundary)
//   s(x) = c(x) * La * A(x)
//
// The cache is sparse the way the pool is: one R16 UNORM value per voxel of
// every resident slot, apron included, in an image with the atlas's slot grid
// (so the shader finds a voxel's cache value with the same page entry and
// the same weights as its data value). Bricks the transfer function makes
// invisible get neither a slot nor a cache brick. A slot is computed when a
// brick arrives in it (streaming keeps the cache in step with the pool) and
// again when a parameter changes; a new transfer function rebuilds the pool
// and with it the cache. Directions: a spherical Fibonacci set (evenly spread
// for any N). Parameters: --ao-radius, --ao-offset, --ao-directions,
// --ao-step, --ao-form (AoParams in technique.h).
#include <chrono>
#include <map>
#include <cmath>
#include <numbers>
#include <optional>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/image.h"
#include "gpu/pipeline.h"
#include "illumination/technique.h"
#include "shaders/shared/frame_params.h"
#include "shaders/shared/ao_params.h"
#include "sparse/errors.h"
#include "sparse/types.h"
#include "streaming/brick_pool.h"
#include "streaming/host_cache.h"
#include "streaming/memory_budget.h"

namespace svi::illumination {

namespace {

constexpr VkFormat kCacheFormat = VK_FORMAT_R16_UNORM;
// Output of one update batch; bounds the staging buffer like the pool's uploads.
constexpr uint64_t kMaxBatchBytes = 4u << 20;

/// N unit directions spread evenly over the sphere (spherical Fibonacci).
std::vector<glm::dvec3> fibonacciDirections(uint32_t n) {
    std::vector<glm::dvec3> d(n);
    const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
    for (uint32_t i = 0; i < n; ++i) {
        const double z = 1 - (2 * (i + 0.5)) / n, r = std::sqrt(std::max(0.0, 1 - z * z)), phi = golden * i;
        d[i] = {r * std::cos(phi), r * std::sin(phi), z};
    }
    return d;
}

}  // namespace

void validate(const AoParams& p) {
    if (!(p.radius > 0 && std::isfinite(p.radius) && p.radius <= 1e4))
        throw InputError("", "--ao-radius", "must be in (0, 10000] delta_ref");
    if (!(p.offset >= 0 && p.offset < p.radius)) throw InputError("", "--ao-offset", "must be in [0, --ao-radius)");
    if (!(p.step >= 1.0 / 64 && p.step <= 1e4)) throw InputError("", "--ao-step", "must be in [1/64, 10000] delta_ref");
    if (p.directions < 1 || p.directions > 4096) throw InputError("", "--ao-directions", "must be 1 to 4096");
    if ((p.radius - p.offset) / p.step > 1e5) throw InputError("", "--ao-step", "more than 100000 segments per ray");
}

namespace {

class LaoCache final : public Cache {
public:
    double update(const VolumeOnDevice& v, const TechniqueParams& tp) override {
        validate(tp.ao);
        const auto t0 = std::chrono::steady_clock::now();
        const streaming::BrickPool& pool = *v.pool;
        const auto extent = v.atlas->extent();
        if (!image_.view() || image_.extent() != extent || computed_.size() != pool.layout().capacity) {
            image_ = gpu::Image();
            reservation_.reset();
            const uint64_t bytes = gpu::Image::requiredBytes(*v.ctx, VK_IMAGE_TYPE_3D, kCacheFormat, extent);
            reservation_ = v.memory->reserve(bytes, "lao cache");
            if (!reservation_)
                throw streaming::BudgetError("the lao cache needs " + sparse::formatBytes(bytes) + ", the budget has " +
                                             sparse::formatBytes(v.memory->available()) + " left");
            image_ = gpu::Image(*v.ctx, VK_IMAGE_TYPE_3D, kCacheFormat, extent);
            computed_.assign(pool.layout().capacity, std::nullopt);
        }
        if (!(tp.ao == params_)) {
            params_ = tp.ao;
            computed_.assign(computed_.size(), std::nullopt);
        }
        std::vector<uint32_t> todo;
        for (uint32_t s = 0; s < computed_.size(); ++s) {
            auto key = pool.keyOfSlot(s);
            if (key && !(computed_[s] && *computed_[s] == *key)) todo.push_back(s);
        }
        if (todo.empty()) return 0;

        const uint32_t edge = pool.layout().slotEdge;
        const uint64_t slotWords = uint64_t(edge) * edge * edge / 2;
        const uint32_t batchSlots = uint32_t(std::clamp<uint64_t>(kMaxBatchBytes / (slotWords * 4), 1, todo.size()));
        const double deltaRef = v.volume->march.w;

        gpu::AoParams ap{};
        const double a = params_.offset * deltaRef, R = params_.radius * deltaRef, dt = params_.step * deltaRef;
        ap.ray = {float(a), float(R), float(dt), float(deltaRef)};
        ap.count = {params_.directions, uint32_t(std::ceil((R - a) / dt - 1e-9)), params_.dirac ? gpu::kAoDirac : gpu::kAoVolumetric, 0};
        std::vector<gpu::vec4> dirs;
        // Each direction as the level-0 index displacement per world unit: A^-1 w.
        const auto& m = v.volume->worldToIndex;
        auto row = [](const gpu::vec4& r, const glm::dvec3& w) { return float(r.x * w.x + r.y * w.y + r.z * w.z); };
        for (const auto& w : fibonacciDirections(params_.directions)) dirs.push_back({row(m[0], w), row(m[1], w), row(m[2], w), 0});

        // The pass's buffers live for this update only; the ledger holds them meanwhile.
        const VkBufferUsageFlags ssbo = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
        const uint64_t outBytes = slotWords * 4 * batchSlots;
        const uint64_t passBytes = sizeof(gpu::FrameParams) + sizeof(ap) + batchSlots * 16 + dirs.size() * 16 + outBytes;
        auto staging = v.memory->reserve(passBytes, "lao update staging");
        if (!staging)
            throw streaming::BudgetError("the lao update needs " + sparse::formatBytes(passBytes) + ", the budget has " +
                                         sparse::formatBytes(v.memory->available()) + " left");
        gpu::Buffer frame(*v.ctx, sizeof(gpu::FrameParams), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device);
        frame.upload(std::as_bytes(std::span(v.volume, 1)));
        gpu::Buffer dirBuf(*v.ctx, dirs.size() * sizeof(gpu::vec4), ssbo, gpu::MemoryUse::Device);
        dirBuf.upload(std::as_bytes(std::span(dirs)));
        gpu::Buffer paramBuf(*v.ctx, sizeof(ap), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device);
        gpu::Buffer batchBuf(*v.ctx, batchSlots * sizeof(gpu::uvec4), ssbo, gpu::MemoryUse::Device);
        gpu::Buffer out(*v.ctx, outBytes, ssbo | VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                        tp.keepCacheValues ? gpu::MemoryUse::Readback : gpu::MemoryUse::Device);
        if (!tp.keepCacheValues) kept_.clear();

        const bool blend = pool.streaming() || pool.blendEntries() > 0;
        if (!pipeline_ || pipelineBlend_ != blend) {
            pipeline_ = std::make_unique<gpu::ComputePipeline>(
                *v.ctx, "ao_update",
                std::vector<gpu::BindingSpec>{{0, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER},
                                              {1, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                                              {2, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER},
                                              {6, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                                              {8, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER},
                                              {10, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER},
                                              {11, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                                              {12, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                                              {13, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER}},
                std::vector<uint32_t>{blend ? 1u : 0u});
            pipelineBlend_ = blend;
        }
        gpu::ComputePipeline& pipe = *pipeline_;
        pipe.bind(0, frame);
        pipe.bind(1, *v.pageTable);
        pipe.bind(2, *v.tfTable);
        pipe.bind(6, *v.requests);
        pipe.bind(8, *v.atlas);
        pipe.bind(10, paramBuf);
        pipe.bind(11, batchBuf);
        pipe.bind(12, dirBuf);
        pipe.bind(13, out);

        for (size_t first = 0; first < todo.size(); first += batchSlots) {
            const uint32_t n = uint32_t(std::min<size_t>(batchSlots, todo.size() - first));
            std::vector<gpu::uvec4> batch(n);
            std::vector<VkBufferImageCopy> copies(n);
            for (uint32_t b = 0; b < n; ++b) {
                const uint32_t slot = todo[first + b];
                const sparse::BrickKey k = *pool.keyOfSlot(slot);
                batch[b] = {slot, k.level, k.x, k.y | (k.z << 16)};
                const streaming::SlotAddress at = pool.address(slot);
                VkBufferImageCopy& c = copies[b];
                c.bufferOffset = b * slotWords * 4;
                c.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
                c.imageOffset = {int32_t(at.x), int32_t(at.y), int32_t(at.z)};
                c.imageExtent = {edge, edge, edge};
            }
            ap.count.w = n;
            paramBuf.upload(std::as_bytes(std::span(&ap, 1)));
            batchBuf.upload(std::as_bytes(std::span(batch)));
            v.ctx->submitAndWait([&](VkCommandBuffer cb) {
                pipe.dispatch(cb, uint32_t((slotWords + 63) / 64), n, 1);
                VkMemoryBarrier written{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
                written.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
                written.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
                vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1,
                                     &written, 0, nullptr, 0, nullptr);
                image_.copy(cb, out, copies);
            });
            for (uint32_t b = 0; b < n; ++b) {
                computed_[todo[first + b]] = pool.keyOfSlot(todo[first + b]);
                if (!tp.keepCacheValues) continue;
                auto& k = kept_[todo[first + b]];
                k.resize(slotWords * 2);
                out.download(std::as_writable_bytes(std::span(k)), b * slotWords * 4);
            }
        }
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }

    void bind(gpu::ComputePipeline& pipe) const override { pipe.bind(9, image_); }
    std::vector<float> values(uint32_t slot) const override {
        auto it = kept_.find(slot);
        if (it == kept_.end()) return {};
        std::vector<float> v(it->second.size());
        for (size_t i = 0; i < v.size(); ++i) v[i] = float(it->second[i]) / 65535.0f;
        return v;
    }
    uint64_t bytes() const override { return image_.bytes(); }
    uint64_t bricks() const override {
        uint64_t n = 0;
        for (const auto& k : computed_) n += k.has_value();
        return n;
    }

private:
    gpu::Image image_;
    std::optional<streaming::Reservation> reservation_;
    std::vector<std::optional<sparse::BrickKey>> computed_;  // per slot: the brick its cache values belong to
    AoParams params_;
    std::unique_ptr<gpu::ComputePipeline> pipeline_;
    bool pipelineBlend_ = false;
    std::map<uint32_t, std::vector<uint16_t>> kept_;  // keepCacheValues: per slot, the unorm16 codes
};

class LocalAmbientOcclusion final : public Technique {
public:
    std::string_view name() const override { return "lao"; }
    std::string_view description() const override {
        return "local ambient occlusion (Hernell et al. 2010): ambient light through a neighbourhood of radius R, cached per brick";
    }
    bool needsGradient() const override { return false; }
    bool usesLights() const override { return false; }
    unsigned invalidatedBy() const override { return kOnTransferFunction; }
    std::vector<gpu::BindingSpec> extraBindings() const override {
        return {{9, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER}};
    }
    std::unique_ptr<Cache> makeCache() const override { return std::make_unique<LaoCache>(); }
    uint32_t cacheBytesPerVoxel() const override { return 2; }
};

}  // namespace

const Technique& laoTechnique() {
    static const LocalAmbientOcclusion t;
    return t;
}

}  // namespace svi::illumination
