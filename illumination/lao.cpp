// lao: local ambient occlusion (Hernell, Ljung, Ynnerman, VG 2007 / TVCG
// 2010; survey eq. 11-12). The whole technique: its cache, its update pass
// (shaders/ao_update.comp) and its shading (shaders/techniques/lao.glsl).
//
//   A(x) = 1/N sum_i 1/(R - a) int_a^R T(x + a w_i, x + s w_i) ds   (volumetric, g_A = 1/(R - a))
//   A(x) = 1/N sum_i T(x + a w_i, x + R w_i)                         (Dirac: light at the boundary)
//   s(x) = c(x) * (La A(x) + sum_l Ll (kd max(n.wi, 0) + ks max(n.h, 0)^shininess))
//
// The ambient term is A's: the fraction of the ambient light La that reaches
// x (so ka does not scale it). The lights' gradient terms are phong's, as in
// the papers, where local ambient occlusion shades beside diffuse lights; a
// frame without --light has none (the default is occlusion alone, the
// picture the technique is named for).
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
// --ao-step, --ao-form, --ao-spacing (AoParams in technique.h). With a
// spacing s > 1 the cache is a coarser grid on the same slots (as sh's):
// B/s + 2 texels per slot edge, each A at the centre of its s^3 voxels,
// about s^3 times fewer rays; the frame interpolates it (latticeCell).
// With a far distance D (--ao-far, --ao-far-level L) the rays sample, beyond
// D, a whole coarser level L of the store (FarField) in steps 2^L times
// longer: the papers' multiresolution sampling farther from x.
#include <algorithm>
#include <chrono>
#include <map>
#include <set>
#include <cstdio>
#include <cmath>
#include <numbers>
#include <optional>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/image.h"
#include "gpu/pipeline.h"
#include "illumination/slot_cache.h"
#include "illumination/technique.h"
#include "shaders/shared/frame_params.h"
#include "shaders/shared/ao_params.h"
#include "sparse/errors.h"
#include "sparse/types.h"
#include "streaming/atlas_format.h"
#include "streaming/brick_pool.h"
#include "streaming/brick_walk.h"
#include "streaming/host_cache.h"
#include "streaming/memory_budget.h"

namespace svi::illumination {

void validate(const AoParams& p) {
    if (!(p.radius > 0 && std::isfinite(p.radius) && p.radius <= 1e4))
        throw InputError("", "--ao-radius", "must be in (0, 10000] delta_ref");
    if (!(p.offset >= 0 && p.offset < p.radius)) throw InputError("", "--ao-offset", "must be in [0, --ao-radius)");
    if (!(p.step >= 1.0 / 64 && p.step <= 1e4)) throw InputError("", "--ao-step", "must be in [1/64, 10000] delta_ref");
    if (p.directions < 1 || p.directions > 4096) throw InputError("", "--ao-directions", "must be 1 to 4096");
    if ((p.radius - p.offset) / p.step > 1e5) throw InputError("", "--ao-step", "more than 100000 segments per ray");
    if (p.spacing != 1 && p.spacing != 2 && p.spacing != 4 && p.spacing != 8)
        throw InputError("", "--ao-spacing", "must be 1, 2, 4 or 8 voxels");
    if (p.far != 0 && !(p.far > p.offset && p.far < p.radius))
        throw InputError("", "--ao-far", "must be 0 (none) or in (--ao-offset, --ao-radius)");
    if (p.farLevel < 1 || p.farLevel >= gpu::kMaxLevels) throw InputError("", "--ao-far-level", "must be 1 to 15");
}

namespace {

// One R16 UNORM value per texel, at the parameters' spacing.
SlotCacheFormat cacheFormat(const AoParams& p) { return {VK_FORMAT_R16_UNORM, 1, std::max(p.spacing, 1u)}; }

// Voxels of data around a brick that its A reads at `level`: the rays (R
// delta_ref, at most R level-0 voxels), a coarser texel's start up to its
// spacing beyond the brick, and the trilinear cell.
uint32_t walkHalo(const AoParams& p, uint32_t level) {
    return uint32_t(std::ceil(p.radius / double(1u << level))) + p.spacing + 2;
}

// What lao's brick walk (LaoCache::walkUpdate) holds at level 0, its
// largest: the neighbourhood on the host (floats) and on the device
// (DenseNeighbourhood); 0 where its halo passes the brick (no walk).
uint64_t walkBytes(const AoParams& p, const sparse::StoreInfo& info) {
    const uint32_t halo = walkHalo(p, 0);
    if (halo > info.brickSize) return 0;
    const uint64_t E = info.brickSize + 2 * halo;
    return E * E * E * 4 + DenseNeighbourhood::bytes(info.brickSize, halo, streaming::chooseEncoding(info).bytesPerVoxel());
}

class LaoCache final : public Cache {
public:
    double update(const VolumeOnDevice& v, const TechniqueParams& tp) override {
        validate(tp.ao);
        const auto t0 = std::chrono::steady_clock::now();
        passes_.clear();
        // Rays of R delta_ref reach at most R level-0 voxels (delta_ref is
        // the smallest spacing), and the slot's apron and trilinear cell
        // one voxel of its level each: a streamed neighbour's arrival makes
        // the slots around it stale.
        // A coarser texel's rays start up to its spacing beyond the brick.
        const uint32_t B = v.pool->layout().brickSize;
        if (tp.ao.spacing >= B)
            throw InputError("", "--ao-spacing", "must be less than the brick size (" + std::to_string(B) + ")");
        const uint32_t levels = uint32_t(v.store->info().levels.size());
        if (tp.ao.far > 0 && tp.ao.farLevel >= levels)
            throw InputError("", "--ao-far-level", "the store has levels 0 to " + std::to_string(levels - 1));
        cache_.setFormat(cacheFormat(tp.ao));
        cache_.fit(v);
        // In a streaming pool each brick's A comes from its own neighbourhood
        // in the store (walkHalo, through walkBricks: walkUpdate), bit for bit
        // what a resident pool of its level gives, so it depends on no
        // neighbour's residency; else from the pool around it.
        // (Where the ledger, the cache's image taken, has not the walk's buffers
        // left, which a budget of a few MiB can leave it, the pool's path: a
        // stream that recomputes more, not an error.)
        const bool walk = v.streaming && v.hostCache && walkHalo(tp.ao, 0) <= B &&
                          (v.hostMemory ? v.hostMemory : v.memory)->available() >= walkBytes(tp.ao, v.store->info());
        if (walk)
            cache_.setReach(0, 0);
        else
            cache_.setReach(uint32_t(std::ceil(tp.ao.radius)) + 1, tp.ao.spacing + 1);
        AoParams key = tp.ao;
        key.progressive = false;  // how the cache gets there, not what it holds
        if (!(key == params_)) {
            params_ = key;
            cache_.invalidate();
            refinements_.clear();
        }
        // What the cache file holds under these parameters needs no pass.
        const std::string fileKey = this->fileKey();
        const auto stale = cache_.stale(*v.pool);
        auto todo = cache_.load(v, stale, fileKey, tp.keepCacheValues);
        uint32_t directions = params_.directions;
        if (!refinements_.empty()) {
            // A refinement: every slot again with the next count of directions
            // (what the cache file holds is the last count's: taken as it is).
            cache_.invalidate();
            todo = cache_.load(v, cache_.stale(*v.pool), fileKey, tp.keepCacheValues);
            directions = refinements_.front();
            refinements_.erase(refinements_.begin());
            if (todo.empty()) refinements_.clear();
        } else if (tp.ao.progressive && directions >= 4 && !todo.empty() && todo.size() == v.pool->resident()) {
            // A whole new cache (a new transfer function or parameter): first
            // with a quarter of the directions or fewer, each count a spherical
            // Fibonacci set of its own, 4x the count in each frame after.
            auto counts = progressiveDirections(directions);
            directions = counts.front();
            refinements_.assign(counts.begin() + 1, counts.end());
        }
        const auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
        if (todo.empty()) return stale.empty() ? 0 : elapsed();  // up to date, or loaded from the cache file

        const double deltaRef = v.volume->march.w;
        gpu::AoParams ap{};
        const double a = params_.offset * deltaRef, R = params_.radius * deltaRef, dt = params_.step * deltaRef;
        ap.ray = {float(a), float(R), float(dt), float(deltaRef)};
        ap.count = {directions, uint32_t(std::ceil((R - a) / dt - 1e-9)),
                    params_.dirac ? gpu::kAoDirac : gpu::kAoVolumetric, 0};
        // The far zone: segments of the step up to D, then of 2^L steps through level L.
        far_.fit(v, params_.far > 0 ? params_.farLevel : 0);
        if (params_.far > 0) {
            const double D = params_.far * deltaRef, scale = double(1u << params_.farLevel), farStep = dt * scale;
            ap.count.y = uint32_t(std::ceil((D - a) / dt - 1e-9));
            ap.count.w = uint32_t(std::ceil((R - D) / farStep - 1e-9));
            ap.far = {float(D), float(farStep), float(scale), 0};
        }
        // An invocation of the pass computes two texels (slot_pass.glsl).
        refusePastLoopLimit(v, 2, directions, uint64_t(ap.count.y) + ap.count.w, true, "--ao-directions",
                            "a longer --ao-step");
        // Each direction as the level-0 index displacement per world unit: A^-1 w.
        std::vector<gpu::vec4> dirs;
        for (const auto& w : fibonacciDirections(directions)) dirs.push_back(toIndex(*v.volume, w));
        gpu::Buffer paramBuf(*v.ctx, sizeof(ap), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device, gpu::kPassParameters);
        paramBuf.upload(std::as_bytes(std::span(&ap, 1)));
        gpu::Buffer dirBuf(*v.ctx, dirs.size() * sizeof(gpu::vec4), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT,
                           gpu::MemoryUse::Device, gpu::kPassParameters);
        dirBuf.upload(std::as_bytes(std::span(dirs)));
        // A is read by the frame alone: texels no visible sample reads are
        // not computed (on a coarser grid, those no visible sample's lattice
        // cell holds).
        gpu::ComputePipeline& pipe = aoUpdatePass(v, far_.active() ? &far_ : nullptr, false, true, params_.spacing, walk);
        pipe.bind(10, paramBuf);
        pipe.bind(12, dirBuf);
        // The first versions are not kept: the file holds what the parameters say.
        const std::string writeKey = refinements_.empty() ? fileKey : std::string();
        passes_ = {{"ao", walk ? walkUpdate(v, pipe, todo, tp.keepCacheValues, writeKey)
                               : cache_.compute(v, pipe, todo, tp.keepCacheValues, writeKey)}};
        return elapsed();
    }

    void bind(gpu::ComputePipeline& pipe) const override { pipe.bind(9, cache_.image()); }
    uint64_t bytes() const override { return cache_.bytes() + far_.bytes(); }
    uint64_t bricks() const override { return cache_.bricks(); }
    std::vector<float> values(uint32_t slot) const override { return cache_.values(slot); }
    bool refining() const override { return !refinements_.empty(); }
    std::vector<std::pair<std::string, double>> figures() const override {
        return {{"bricks_loaded", double(cache_.loaded())},
                {"bricks_computed", double(cache_.computedBricks())},
                {"bricks_walked", double(walked_)}};
    }

private:
    // lao in a streaming pool: each slot of `todo` computed from its brick's
    // neighbourhood in the store, level by level through walkBricks (the
    // module ao_update_dense reads it, dense_source.glsl), one slot a pass.
    // dense_source.glsl reads the data exactly as the page table would in a
    // resident pool of the slot's level. Returns the seconds it took.
    double walkUpdate(const VolumeOnDevice& v, gpu::ComputePipeline& pipe, const std::vector<uint32_t>& todo,
                      bool keepValues, const std::string& writeKey) {
        const auto t0 = std::chrono::steady_clock::now();
        std::map<uint32_t, std::set<std::tuple<uint32_t, uint32_t, uint32_t>>> byLevel;
        for (uint32_t slot : todo) {
            const auto k = *v.pool->keyOfSlot(slot);
            byLevel[k.level].insert({k.x, k.y, k.z});
        }
        streaming::MemoryBudget& host = v.hostMemory ? *v.hostMemory : *v.memory;
        for (const auto& [level, keys] : byLevel) {
            const uint32_t halo = walkHalo(params_, level);
            DenseNeighbourhood data(v, halo, "lao brick walk");
            data.bind(pipe);
            streaming::WalkOptions w;
            w.level = level;
            w.halo = halo;
            w.filter = [&keys = keys](const sparse::BrickKey& k) { return keys.count({k.x, k.y, k.z}) > 0; };
            streaming::walkBricks(*v.hostCache, host, w, [&](const streaming::Neighbourhood& n) {
                data.set(n);
                v.ctx->submitAndWait([&](VkCommandBuffer cb) { data.record(cb); });
                const uint32_t slot = *v.pool->slotOf(n.key());
                cache_.compute(v, pipe, std::span(&slot, 1), keepValues, writeKey);
                ++walked_;
            });
        }
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }

    // The parameters a brick's values depend on, as the cache file's key.
    std::string fileKey() const {
        char k[160];
        // The texel spacing is in the cache file's own key (SlotCache::fileKey).
        std::snprintf(k, sizeof k, "lao radius %.17g offset %.17g step %.17g directions %u %s", params_.radius,
                      params_.offset, params_.step, params_.directions, params_.dirac ? "dirac" : "volumetric");
        std::string key = k;
        // Without a far zone the key is what it was, so existing cache files stay valid.
        if (params_.far > 0) {
            std::snprintf(k, sizeof k, " far %.17g level %u", params_.far, params_.farLevel);
            key += k;
        }
        return key;
    }

    SlotCache cache_{"lao cache"};
    FarField far_;
    AoParams params_;
    uint64_t walked_ = 0;  // slots computed from their neighbourhood in the store (walkUpdate)
    // --ao-progressive: the direction counts of the refinements still to
    // come (progressiveDirections); empty: the cache holds its parameters' values.
    std::vector<uint32_t> refinements_;
};

class LocalAmbientOcclusion final : public Technique {
public:
    std::string_view name() const override { return "lao"; }
    std::string_view description() const override {
        return "local ambient occlusion (Hernell et al. 2010): ambient light through a neighbourhood of radius R, cached per "
               "brick, plus gradient lights (--light)";
    }
    bool usesLights() const override { return true; }
    std::vector<Light> defaultLights(const glm::dvec3&) const override { return {}; }
    // Constant 1: whether the frame has lights. Without, the gradient code
    // is compiled out: merely present, it slowed lavapipe's unlit frames
    // 1.8x (0.37 s to 0.66 s, the default scene at 512^2).
    // Constant 2: the cache's texel spacing.
    std::vector<uint32_t> specialization(const TechniqueParams& tp, size_t lights) const override {
        return {lights > 0 ? 1u : 0u, tp.ao.spacing};
    }
    std::vector<gpu::BindingSpec> extraBindings() const override {
        return {{9, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER}};
    }
    std::unique_ptr<Cache> makeCache() const override { return std::make_unique<LaoCache>(); }
    uint32_t refinementFrames(const TechniqueParams& tp) const override {
        return tp.ao.progressive ? uint32_t(progressiveDirections(tp.ao.directions).size()) : 1;
    }
    double cacheBytesPerVoxel(const TechniqueParams& tp, uint32_t brickSize) const override {
        return cacheFormat(tp.ao).bytesPerSlotVoxel(brickSize);
    }
    // The far field's peak (FarField::fit): the image, its staging, one
    // source slab and row. The image's rows are taken as padded to 256 bytes
    // and its slices to 8 rows, more than the driver's tiling needs
    // (lavapipe: 64 bytes by 4 rows; a 17^3 u8 image takes 21 760 bytes).
    uint64_t cacheFixedBytes(const TechniqueParams& tp, const sparse::StoreInfo& info, bool streaming) const override {
        // A streaming pool's brick walk (walkUpdate).
        const uint64_t walk = streaming ? walkBytes(tp.ao, info) : 0;
        if (tp.ao.far == 0 || tp.ao.farLevel >= info.levels.size()) return walk;
        const auto& d = info.levels[tp.ao.farLevel].dims;
        const uint64_t bpv = streaming::chooseEncoding(info).bytesPerVoxel(), row = (d[0] + 1) * bpv;
        const uint64_t image = (row + 255) / 256 * 256 * ((d[1] + 1 + 7) / 8 * 8) * (d[2] + 1);
        const uint64_t staging = row * (d[1] + 1) * (d[2] + 1);
        const uint64_t slab = d[0] * d[1] * std::min<uint64_t>(d[2], info.brickSize) * sparse::bytesOf(info.type);
        return walk + image + staging + slab + row;
    }
};

}  // namespace

const Technique& laoTechnique() {
    static const LocalAmbientOcclusion t;
    return t;
}

}  // namespace svi::illumination
