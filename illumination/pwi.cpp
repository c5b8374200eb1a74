// pwi: piecewise integration of global light (Hernell, Ljung, Ynnerman, VG/PBG
// 2008; survey eq. 35). The whole technique: its two caches, its two passes
// and its shading (shaders/techniques/pwi.glsl).
//
//   T_seg(x) = T(x, x + L w_l)                  first pass: ao_update.comp with the one
//                                               direction w_l towards the light, Dirac form
//                                               (a point light: over min(L, |p_l - x|))
//   T_l(x)   = prod_n T_seg(x + n L w_l)        second pass: pwi_chain.comp, n while inside the
//                                               volume (a point light: and while n L < |p_l - x|)
//   s(x)     = c(x) (La ka + Ll (T_l(x) p(theta) + W S(x)))
//                                               single scattering, Henyey-Greenstein phase
//                                               normalised so that the isotropic one is 1, and
//                                               with --pwi-scatter W > 0 the paper's first-order
//                                               in-scattering treated as emission:
//   E_seg(x) = int_0^L T(x, x + s w_l) sigma_t c ds        beside T_seg (first pass)
//   S(x)     = sum_n prod_{k<n} T_seg(x_k) E_seg(x_n)      beside T_l (second pass): the
//                                               emission of the whole shadow ray, towards x
//
// Both caches are SlotCaches (R16 on the atlas's slot grid, apron included):
// sparse like the pool, a value per voxel of every resident brick. A new
// light (direction or position), L or step recomputes both; the camera and
// the phase are free (the phase is shading's). One light, directional or
// point, inside the volume or out; the default is a directional one from
// above the front right, not the headlight, under which shadows would fall
// out of sight.
//
// Out of core: a streaming pool holds some bricks of some levels, and a
// chain crosses bricks that are not resident. Its T_l comes from the light
// sweep instead: every brick of a level, nearest the light first (along a
// directional one, outwards from a point light) through
// streaming::walkBricks, each brick's chains ending in the T_l of the
// neighbours nearer the light, written to the cache file (PwiCache::sweep,
// shaders/pwi_sweep.comp). A slot of that level then loads its brick's
// record, whatever else is resident; the sweep's working set is one
// brick's (sweepBytes), not the volume's. Only a segment too long for the
// walk's halo keeps the chains on the pool, as resident: a brick arriving
// recomputes its segments and then every chain.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <unistd.h>
#include <glm/geometric.hpp>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/pipeline.h"
#include "illumination/cache_file.h"
#include "illumination/slot_cache.h"
#include "illumination/technique.h"
#include "shaders/shared/frame_params.h"
#include "shaders/shared/ao_params.h"
#include "sparse/errors.h"
#include "streaming/atlas_format.h"
#include "streaming/brick_assembler.h"
#include "streaming/brick_pool.h"
#include "streaming/brick_walk.h"
#include "streaming/host_cache.h"

namespace svi::illumination {

void validate(const PwiParams& p) {
    if (!(p.segment >= 1.0 / 64 && p.segment <= 1e4)) throw InputError("", "--pwi-segment", "must be in [1/64, 10000] delta_ref");
    if (!(p.step >= 1.0 / 64 && p.step <= 1e4)) throw InputError("", "--pwi-step", "must be in [1/64, 10000] delta_ref");
    if (p.segment / p.step > 1e5) throw InputError("", "--pwi-step", "more than 100000 steps per segment");
    if (!(p.scatter >= 0 && p.scatter <= 1e3)) throw InputError("", "--pwi-scatter", "must be in [0, 1000]");
}

namespace {

// A cache file of this process's own that is never committed (its records
// live in an unnamed file, sparse::AtomicFile): a name no other one takes.
std::string privateCachePath(const std::string& what) {
    static std::atomic<uint64_t> made{0};
    return (std::filesystem::temp_directory_path() /
            ("svi-pwi-" + what + "-" + std::to_string(::getpid()) + "-" + std::to_string(made++) + ".svicache"))
        .string();
}

// Voxels of data around a brick that the sweep's segments read at `level`:
// a segment (L <= segment delta_ref level-0 voxels along any axis), the
// apron texel and the trilinear cell.
uint32_t sweepHalo(const PwiParams& p, uint32_t level) {
    return uint32_t(std::ceil(p.segment / double(1u << level))) + 2;
}

// The sweep's parameters (SweepBlock of shaders/pwi_sweep.comp, std140).
struct SweepBlock {
    gpu::vec4 toLight, light, ray;
    uint32_t sizes[4], counts[4];
};
constexpr uint64_t kSweepBlockBytes = sizeof(SweepBlock);

// The light sweep's working set (PwiCache::sweep) for bricks of B^3 with
// `halo` voxels of data around them (rgba: records with in-scattering): on
// the device the data (in the atlas's codes, DenseNeighbourhood), the
// segments, 8 record places (7 upstream, the output) and the parameters;
// on the host the walk's neighbourhood, the upstream records as read and the
// output as read back.
struct SweepBytes {
    uint64_t device = 0, host = 0;
};
SweepBytes sweepBytes(uint32_t B, uint32_t halo, bool rgba, uint32_t bytesPerVoxel) {
    const uint64_t E = B + 2, data = uint64_t(B + 2 * halo) * (B + 2 * halo) * (B + 2 * halo) * 4;
    const uint64_t record = E * E * E * (rgba ? 8 : 2), segments = E * E * E * (rgba ? 16 : 4);
    return {sizeof(gpu::FrameParams) + kSweepBlockBytes + DenseNeighbourhood::bytes(B, halo, bytesPerVoxel) +
                segments + 9 * record,
            data + 9 * record};
}

class PwiCache final : public Cache {
public:
    double update(const VolumeOnDevice& v, const TechniqueParams& tp) override {
        passes_.clear();
        validate(tp.pwi);
        // T_seg = 1 in invisible bricks holds only while a segment stays in
        // one brick's neighbourhood.
        const uint32_t B = v.volume->volumeDims.w;
        if (tp.pwi.segment > B)
            throw InputError("", "--pwi-segment", "must be at most the brick size (" + std::to_string(B) + " delta_ref)");
        validatePhaseG(tp.phaseG);
        if (!v.lights || v.lights->size() != 1)
            throw InputError("", "--light", "pwi takes one light (dir:X,Y,Z or point:X,Y,Z)");
        const Light& light = v.lights->front();
        const bool point = light.kind == Light::Kind::Point;
        // Directional: the direction towards the light; point: its position.
        const glm::dvec3 where = point ? light.vector : -glm::normalize(light.vector);
        const auto t0 = std::chrono::steady_clock::now();
        // In-scattering keeps each segment's emission beside its
        // transmittance, and the chained light beside T_l; its weight is
        // shading's alone.
        const bool scatter = tp.pwi.scatter > 0;
        const SlotCacheFormat format{scatter ? VK_FORMAT_R16G16B16A16_SNORM : VK_FORMAT_R16_UNORM};
        segments_.setFormat(format);
        light_.setFormat(format);
        light_.fit(v);  // the segments' image only where chains run on the pool (below)
        PwiParams key = tp.pwi;
        key.scatter = scatter;
        if (!(key == params_) || point != point_ || where != where_) {
            params_ = key;
            point_ = point;
            where_ = where;
            segments_.invalidate();
            light_.invalidate();
            swept_.clear();
        }
        const std::string fileKey = this->fileKey();
        const auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
        // A streaming pool takes T_l from the light sweep, level by level,
        // through the cache file (the user's, else a private one): a slot's
        // values then do not depend on what else is resident, so neither
        // segments nor chains run on the pool.
        if (v.streaming) {
            if (!v.cacheFile && !privateFile_)
                privateFile_ = std::make_unique<CacheFile>(privateCachePath("light"));
            VolumeOnDevice w = v;
            if (!w.cacheFile) w.cacheFile = privateFile_.get();
            auto todo = light_.stale(*w.pool);
            if (todo.empty()) return 0;
            todo = light_.load(w, todo, fileKey, tp.keepCacheValues);
            std::set<uint32_t> levels;
            for (uint32_t slot : todo) levels.insert(w.pool->keyOfSlot(slot)->level);
            double sweepSeconds = 0;
            bool swept = false;
            for (uint32_t level : levels)
                if (!swept_.count(level) && sweepHalo(level) <= w.volume->volumeDims.w) {
                    sweepSeconds += sweep(w, level, fileKey);
                    swept_.insert(level);
                    swept = true;
                }
            if (swept) {
                passes_.push_back({"sweep", sweepSeconds});
                todo = light_.load(w, todo, fileKey, tp.keepCacheValues);
            }
            if (todo.empty()) return elapsed();
            // What the sweep could not give (a halo beyond the brick size): chains on the pool.
        }
        segments_.fit(v);
        auto segTodo = segments_.stale(*v.pool);
        if (!segTodo.empty()) light_.invalidate();  // a new segment changes the chains through it
        if (segTodo.empty() && light_.stale(*v.pool).empty()) return 0;
        // What the cache file holds under these parameters needs no pass
        // (the chains' segments are loaded too: a chain not on file crosses them).
        segTodo = segments_.load(v, segTodo, fileKey, tp.keepCacheValues);
        const auto lightTodo = light_.load(v, light_.stale(*v.pool), fileKey, tp.keepCacheValues);
        if (segTodo.empty() && lightTodo.empty()) return elapsed();

        const double deltaRef = v.volume->march.w, L = params_.segment * deltaRef, dt = params_.step * deltaRef;
        const gpu::vec4 dq = point ? gpu::vec4{} : toIndex(*v.volume, where);
        const gpu::vec4 lightAt = point ? toIndexPosition(*v.volume, where) : gpu::vec4{};
        if (!segTodo.empty()) {
            gpu::AoParams ap{};
            ap.ray = {0, float(L), float(dt), float(deltaRef)};
            ap.count = {1, uint32_t(std::ceil(L / dt - 1e-9)), gpu::kAoDirac, 0};
            ap.light = lightAt;
            gpu::Buffer paramBuf(*v.ctx, sizeof(ap), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device, gpu::kPassParameters);
            paramBuf.upload(std::as_bytes(std::span(&ap, 1)));
            gpu::Buffer dirBuf(*v.ctx, sizeof(gpu::vec4), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, gpu::MemoryUse::Device, gpu::kPassParameters);
            dirBuf.upload(std::as_bytes(std::span(&dq, 1)));
            gpu::ComputePipeline& pipe = aoUpdatePass(v, nullptr, scatter);
            pipe.bind(10, paramBuf);
            pipe.bind(12, dirBuf);
            passes_.push_back({"segments", segments_.compute(v, pipe, segTodo, tp.keepCacheValues, fileKey)});
        }
        const gpu::vec4 chain[2] = {{dq.x, dq.y, dq.z, float(L)}, lightAt};  // PwiBlock of pwi_chain.comp
        gpu::Buffer chainBuf(*v.ctx, sizeof(chain), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device, gpu::kPassParameters);
        chainBuf.upload(std::as_bytes(std::span(chain)));
        const auto spec = slotPassSpecialization(v, scatter);
        gpu::ComputePipeline& chainPass = v.pipelines->get(
            *v.ctx, "pwi_chain",
            slotPassBindings({{9, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER}, {10, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER}}), spec);
        chainPass.bind(9, segments_.image());
        chainPass.bind(10, chainBuf);
        if (!lightTodo.empty())
            passes_.push_back({"chains", light_.compute(v, chainPass, lightTodo, tp.keepCacheValues, fileKey)});
        return elapsed();
    }

    void bind(gpu::ComputePipeline& pipe) const override { pipe.bind(9, light_.image()); }
    uint64_t bytes() const override { return segments_.bytes() + light_.bytes(); }
    uint64_t bricks() const override { return light_.bricks(); }
    std::vector<float> values(uint32_t slot) const override { return light_.values(slot); }
    std::vector<std::pair<std::string, double>> figures() const override {
        return {{"bricks_loaded", double(segments_.loaded() + light_.loaded())},
                {"bricks_computed", double(segments_.computedBricks() + light_.computedBricks())},
                {"bricks_swept", double(sweptBricks_)}};
    }

private:
    // The parameters and the light a brick's values depend on, as the cache file's key.
    std::string fileKey() const {
        char k[256];
        std::snprintf(k, sizeof k, "pwi segment %.17g step %.17g %s %.17g,%.17g,%.17g", params_.segment, params_.step,
                      point_ ? "point light at" : "light towards", where_.x, where_.y, where_.z);
        return k;
    }

    uint32_t sweepHalo(uint32_t level) const { return illumination::sweepHalo(params_, level); }
    double sweep(const VolumeOnDevice& v, uint32_t level, const std::string& fileKey);

    SlotCache segments_{"pwi segment cache"}, light_{"pwi light cache"};
    PwiParams params_;
    bool point_ = false;
    glm::dvec3 where_{0.0};
    std::set<uint32_t> swept_;  // levels whose visible bricks' T_l the cache file holds from a sweep
    std::unique_ptr<CacheFile> privateFile_;  // the sweep's records without a cache file of the user's
    uint64_t sweptBricks_ = 0;                // bricks the sweeps computed, empty and invisible ones included
};

// The light sweep (a streaming pool): T_l of every brick of one level,
// visited by streaming::walkBricks nearest the light first (along a
// directional light, or by the L1 distance to a point light) with its data
// and a halo for its segments; shaders/pwi_sweep.comp computes the brick's
// segments and then its chains, each chain ending in the record (T_l, and S
// with in-scattering) of the neighbour nearer the light that it enters.
// Every brick of the level gets a record, invisible and empty ones too
// (their T_seg is 1, so their chains only carry the light across):
// visible bricks' records go to the cache file as the pool's "pwi light
// cache" bricks, under the same key (a slot loads them), the others to a
// file of the sweep's own, dropped after it. A brick's upstream neighbours
// are read back from those files, so what the sweep holds is one brick's
// neighbourhood and buffers (sweepBytes), whatever the volume's size.
// Returns the seconds it took.
double PwiCache::sweep(const VolumeOnDevice& v, uint32_t level, const std::string& fileKey) {
    const auto t0 = std::chrono::steady_clock::now();
    const sparse::Store& store = *v.store;
    const sparse::StoreInfo& info = store.info();
    const sparse::LevelInfo& lv = info.levels[level];
    const uint32_t B = info.brickSize, E = B + 2, halo = sweepHalo(level);
    const bool rgba = params_.scatter > 0;  // records of (T_l, S): in-scattering
    const uint64_t texels = uint64_t(E) * E * E, recordWords = rgba ? 2 * texels : texels / 2;
    const uint64_t dataBytes = uint64_t(B + 2 * halo) * (B + 2 * halo) * (B + 2 * halo) * 4;
    const double deltaRef = v.volume->march.w, L = params_.segment * deltaRef, dt = params_.step * deltaRef;
    const double s = double(1u << level);
    // Directional: the index displacement towards the light; point: the
    // light's level-0 index position, and in this level's voxels.
    const gpu::vec4 dq = point_ ? gpu::vec4{} : toIndex(*v.volume, where_);
    const gpu::vec4 lightAt = point_ ? toIndexPosition(*v.volume, where_) : gpu::vec4{};
    const glm::dvec3 lightInLevel = (glm::dvec3(lightAt.x, lightAt.y, lightAt.z) - 0.5 * (s - 1)) / s;
    // Per brick and axis the light's side: the neighbour a chain may end in.
    // A point light within the brick's texel range along an axis: none
    // there (the chains stay in the range along it).
    auto sides = [&](const sparse::BrickKey& k) {
        auto sign = [](double x) { return x > 0 ? 1 : x < 0 ? -1 : 0; };
        if (!point_) return std::array<int, 3>{sign(dq.x), sign(dq.y), sign(dq.z)};
        const double b[3] = {double(k.x) * B, double(k.y) * B, double(k.z) * B};
        std::array<int, 3> side{};
        for (int a = 0; a < 3; ++a) {
            const double l = lightInLevel[a] - b[a];
            side[size_t(a)] = l < -1 ? -1 : l > B ? 1 : 0;
        }
        return side;
    };
    // Links a chain takes at most across the brick's texel range: along the
    // light's longest axis, or for a point light its diagonal in links no
    // shorter than L over the largest spacing (|A^-1 w| >= 1 / that).
    const auto& sp = info.spacing;
    const double longest = point_ ? L / s / std::max({sp[0], sp[1], sp[2]}) / std::sqrt(3.0)
                                  : std::max({std::abs(dq.x), std::abs(dq.y), std::abs(dq.z)}) * L / s;
    const uint32_t links = uint32_t(std::ceil((B + 2) / longest)) + 2;

    // The buffers are device memory (v.memory), the rest host memory
    // (v.hostMemory; on lavapipe the same ledger). The walk reserves its
    // neighbourhood itself.
    streaming::MemoryBudget& device = *v.memory;
    streaming::MemoryBudget& host = v.hostMemory ? *v.hostMemory : *v.memory;
    const std::string owner = "pwi light sweep";
    const SweepBytes need = sweepBytes(B, halo, rgba, v.encoding->bytesPerVoxel());
    DenseNeighbourhood data(v, halo, owner);  // reserves its own share of need.device
    auto heldDevice = device.reserve(need.device - DenseNeighbourhood::bytes(B, halo, v.encoding->bytesPerVoxel()), owner);
    auto heldHost = heldDevice ? host.reserve(need.host - dataBytes, owner) : std::nullopt;
    if (!heldDevice || !heldHost)
        throw streaming::BudgetError("the pwi light sweep needs " + sparse::formatBytes(need.device + need.host) +
                                     ", the budget has " + sparse::formatBytes(host.available()) + " left");
    const VkBufferUsageFlags ssbo = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, ubo = VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT;
    gpu::Buffer frame(*v.ctx, sizeof(gpu::FrameParams), ubo, gpu::MemoryUse::Device, owner);
    frame.upload(std::as_bytes(std::span(v.volume, 1)));
    gpu::Buffer params(*v.ctx, kSweepBlockBytes, ubo, gpu::MemoryUse::Device, owner);
    gpu::Buffer segs(*v.ctx, texels * (rgba ? 16 : 4), ssbo, gpu::MemoryUse::Device, owner);
    gpu::Buffer window(*v.ctx, 8 * recordWords * 4, ssbo, gpu::MemoryUse::Device, owner);
    gpu::Buffer out(*v.ctx, recordWords * 4, ssbo, gpu::MemoryUse::Readback, owner);
    const std::vector<gpu::BindingSpec> bindings{{0, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER},
                                                 {2, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER},
                                                 {20, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER},
                                                 {21, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER},
                                                 {22, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                                                 {23, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                                                 {24, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                                                 {25, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER}};
    // Specialisation constants 0..6: common.glsl's 0 at its default, 5 the pass, 6 the records' format.
    gpu::ComputePipeline& segPass = v.pipelines->get(*v.ctx, "pwi_sweep", bindings, {1, 0, 0, 0, 0, 0, rgba});
    gpu::ComputePipeline& chainPass = v.pipelines->get(*v.ctx, "pwi_sweep", bindings, {1, 0, 0, 0, 0, 1, rgba});
    for (gpu::ComputePipeline* p : {&segPass, &chainPass}) {
        p->bind(0, frame);
        p->bind(2, *v.tfTable);
        p->bind(20, params);
        data.bind(*p);
        p->bind(22, segs);
        p->bind(23, window);
        p->bind(24, out);
    }

    // Where each brick's record goes, and comes back from for the bricks
    // downstream: a visible one's to the cache file, the others' to the
    // sweep's own (unnamed where the system allows: sparse::AtomicFile).
    const std::string name = "pwi light cache", key = light_.fileKey(v, fileKey);
    CacheFile front(privateCachePath("front"));
    auto visible = [&](const sparse::BrickKey& k) {
        const auto range = streaming::neighbourhoodRange(store, k);
        return v.maxOpacity(range[0], range[1]) > 0;
    };
    std::vector<uint32_t> windowWords(8 * recordWords), words(recordWords);
    std::optional<streaming::HostCache> ownCache;
    if (!v.hostCache) ownCache.emplace(store, host, uint64_t(streaming::HostCache::kMinSlots) * info.brickBytes());
    streaming::WalkOptions walk;
    walk.level = level;
    walk.halo = halo;
    // Nearest the light first: along it, or by the L1 distance of the brick
    // to a point light (a neighbour nearer it on every axis it moves along
    // is nearer in that distance).
    walk.direction = std::array<double, 3>{-dq.x, -dq.y, -dq.z};
    if (point_)
        walk.order = [&](const sparse::BrickKey& k) {
            return std::abs(k.x * B + (B - 1) / 2.0 - lightInLevel.x) + std::abs(k.y * B + (B - 1) / 2.0 - lightInLevel.y) +
                   std::abs(k.z * B + (B - 1) / 2.0 - lightInLevel.z);
        };
    walk.filter = [](const sparse::BrickKey&) { return true; };  // every brick: the light crosses empty ones too
    streaming::walkBricks(v.hostCache ? *v.hostCache : *ownCache, host, walk, [&](const streaming::Neighbourhood& n) {
        const sparse::BrickKey k = n.key();
        const bool shows = visible(k);
        const auto side = sides(k);
        uint32_t present = 0;
        for (uint32_t c = 1; c < 8; ++c) {
            if (((c & 1) && !side[0]) || ((c & 2) && !side[1]) || ((c & 4) && !side[2])) continue;
            const int64_t nx = int64_t(k.x) + ((c & 1) ? side[0] : 0), ny = int64_t(k.y) + ((c & 2) ? side[1] : 0),
                          nz = int64_t(k.z) + ((c & 4) ? side[2] : 0);
            if (nx < 0 || ny < 0 || nz < 0 || nx >= lv.bricks[0] || ny >= lv.bricks[1] || nz >= lv.bricks[2]) continue;
            const sparse::BrickKey up{level, uint32_t(nx), uint32_t(ny), uint32_t(nz)};
            const auto into = std::span(windowWords).subspan(c * recordWords, recordWords);
            // Nearer the light, so visited before (walkOrder sorts by the
            // coordinate towards it). A corrupt brick has no record: chains
            // end there, as at the volume border.
            if ((visible(up) ? *v.cacheFile : front).find(name, v.storeDigest, key, up, into)) present |= 1u << c;
        }
        const SweepBlock block{{dq.x, dq.y, dq.z, float(L)},
                               {lightAt.x, lightAt.y, lightAt.z, point_ ? 1.0f : 0.0f},
                               {float(dt), float(deltaRef), 0, float(std::ceil(L / dt - 1e-9))},
                               {0, 0, shows ? 0u : 1u, present},
                               {links, 0, 0, 0}};
        params.upload(std::as_bytes(std::span(&block, 1)));
        if (shows) data.set(n);
        if (present) window.upload(std::as_bytes(std::span(windowWords)));
        v.ctx->submitAndWait([&](VkCommandBuffer cb) {
            if (shows) {
                data.record(cb);
                segPass.dispatch(cb, uint32_t((texels + 63) / 64), 1, 1);
                const VkMemoryBarrier written{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, VK_ACCESS_SHADER_WRITE_BIT,
                                              VK_ACCESS_SHADER_READ_BIT};
                const VkPipelineStageFlags compute = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT;
                vkCmdPipelineBarrier(cb, compute, compute, 0, 1, &written, 0, nullptr, 0, nullptr);
            }
            chainPass.dispatch(cb, uint32_t((recordWords + 63) / 64), 1, 1);
        });
        out.download(std::as_writable_bytes(std::span(words)));
        (shows ? *v.cacheFile : front).add(name, v.storeDigest, key, k, words);
        ++sweptBricks_;
    });
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

class PiecewiseIntegration final : public Technique {
public:
    std::string_view name() const override { return "pwi"; }
    std::string_view description() const override {
        return "piecewise integration (Hernell et al. 2008): transmittance to one directional or point light chained from "
               "cached segments, Henyey-Greenstein phase";
    }
    bool usesLights() const override { return true; }
    std::vector<gpu::BindingSpec> extraBindings() const override {
        return {{9, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER}};
    }
    std::unique_ptr<Cache> makeCache() const override { return std::make_unique<PwiCache>(); }
    // Segments and chains, 2 bytes each, or 8 with in-scattering (RGBA16).
    double cacheBytesPerVoxel(const TechniqueParams& tp, uint32_t) const override { return tp.pwi.scatter > 0 ? 16 : 4; }
    // A streaming pool's light sweep (PwiCache::sweep) at level 0, its
    // largest; none where a segment's halo passes the brick (chains on the pool).
    uint64_t cacheFixedBytes(const TechniqueParams& tp, const sparse::StoreInfo& info, bool streaming) const override {
        const uint32_t halo = sweepHalo(tp.pwi, 0);
        if (!streaming || halo > info.brickSize) return 0;
        const SweepBytes b =
            sweepBytes(info.brickSize, halo, tp.pwi.scatter > 0, streaming::chooseEncoding(info).bytesPerVoxel());
        return b.device + b.host;
    }
    // Constant 1: the cache holds the in-scattered light (shaders/techniques/pwi.glsl).
    std::vector<uint32_t> specialization(const TechniqueParams& tp, size_t) const override {
        return {tp.pwi.scatter > 0 ? 1u : 0u};
    }
    std::vector<Light> defaultLights(const glm::dvec3&) const override {
        Light sun;
        sun.kind = Light::Kind::Directional;
        sun.vector = glm::normalize(glm::dvec3(-0.5, -1, -0.7));
        return {sun};
    }
};

}  // namespace

const Technique& pwiTechnique() {
    static const PiecewiseIntegration t;
    return t;
}

}  // namespace svi::illumination
