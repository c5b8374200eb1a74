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
// the phase are free (the phase is shading's). A brick arriving in a
// streaming pool recomputes its segments and then every chain (a chain
// crosses other bricks). One light, directional or point, inside the volume
// or out; the default is a directional one from above the front right, not
// the headlight, under which shadows would fall out of sight.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <glm/geometric.hpp>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/pipeline.h"
#include "illumination/slot_cache.h"
#include "illumination/technique.h"
#include "shaders/shared/frame_params.h"
#include "shaders/shared/ao_params.h"
#include "sparse/errors.h"
#include "streaming/brick_pool.h"

namespace svi::illumination {

void validate(const PwiParams& p) {
    if (!(p.segment >= 1.0 / 64 && p.segment <= 1e4)) throw InputError("", "--pwi-segment", "must be in [1/64, 10000] delta_ref");
    if (!(p.step >= 1.0 / 64 && p.step <= 1e4)) throw InputError("", "--pwi-step", "must be in [1/64, 10000] delta_ref");
    if (p.segment / p.step > 1e5) throw InputError("", "--pwi-step", "more than 100000 steps per segment");
    if (!(p.scatter >= 0 && p.scatter <= 1e3)) throw InputError("", "--pwi-scatter", "must be in [0, 1000]");
}

namespace {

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
        segments_.fit(v);
        light_.fit(v);
        PwiParams key = tp.pwi;
        key.scatter = scatter;
        if (!(key == params_) || point != point_ || where != where_) {
            params_ = key;
            point_ = point;
            where_ = where;
            segments_.invalidate();
            light_.invalidate();
        }
        auto segTodo = segments_.stale(*v.pool);
        if (!segTodo.empty()) light_.invalidate();  // a new segment changes the chains through it
        if (segTodo.empty() && light_.stale(*v.pool).empty()) return 0;
        // What the cache file holds under these parameters needs no pass
        // (the chains' segments are loaded too: a chain not on file crosses them).
        const std::string fileKey = this->fileKey();
        segTodo = segments_.load(v, segTodo, fileKey, tp.keepCacheValues);
        const auto lightTodo = light_.load(v, light_.stale(*v.pool), fileKey, tp.keepCacheValues);
        const auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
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
                {"bricks_computed", double(segments_.computedBricks() + light_.computedBricks())}};
    }

private:
    // The parameters and the light a brick's values depend on, as the cache file's key.
    std::string fileKey() const {
        char k[256];
        std::snprintf(k, sizeof k, "pwi segment %.17g step %.17g %s %.17g,%.17g,%.17g", params_.segment, params_.step,
                      point_ ? "point light at" : "light towards", where_.x, where_.y, where_.z);
        return k;
    }

    SlotCache segments_{"pwi segment cache"}, light_{"pwi light cache"};
    PwiParams params_;
    bool point_ = false;
    glm::dvec3 where_{0.0};
};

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
