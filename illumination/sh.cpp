// sh: spherical-harmonic visibility for dynamic and environment light
// (Kronander, Jönsson, Löw, Ljungberg, Ynnerman, Unger, TVCG 2012; survey
// section 4.5). The whole technique: its two coefficient caches, their
// update pass (shaders/sh_visibility.comp), the lights' projection and the
// shading (shaders/techniques/sh.glsl).
//
//   local   V_k^L(x) = (4π/N) Σ_i T(x, x + R w_i) Y_k(w_i)
//   global  V_k^G(x) = (4π/N) Σ_i Π_n clamp(Σ_j V_j^L(x + n R w_i) Y_j(w_i), 0, 1) Y_k(w_i)
//   s(x)    = c(x) (1/4π) Σ_k V_k(x) L_k,   L_k = E_k + Σ_dir 4π Ll Y_k(w_l)
//
// E is the environment radiance (a lat-long map or the procedural sky as
// they are; none: the uniform ka La the other techniques call ambient). Both caches are SlotCaches of RGBA snorm layers on a
// grid `spacing` times coarser than the pool's slots: sparse like the pool,
// only bricks the transfer function makes visible, at the level the pool
// holds. Shading reads the one --sh-visibility names; switching costs no
// update. A transfer-function change rebuilds the pool and both caches; a
// light or environment change re-projects the light only (L_k, every frame
// on the host). A brick arriving in a streaming pool recomputes its local
// coefficients and then every global one (a chain crosses other bricks).
#include <chrono>
#include <cstdio>
#include <cmath>
#include <glm/geometric.hpp>
#include <numbers>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/pipeline.h"
#include "illumination/slot_cache.h"
#include "illumination/spherical_harmonics.h"
#include "illumination/technique.h"
#include "shaders/shared/frame_params.h"
#include "shaders/shared/sh_params.h"
#include "sparse/errors.h"
#include "streaming/brick_pool.h"

namespace svi::illumination {

void validate(const ShParams& p) {
    if (p.bands < 2 || p.bands > sh::kMaxBands) throw InputError("", "--sh-bands", "must be 2, 3 or 4");
    if (!(p.radius > 0 && std::isfinite(p.radius) && p.radius <= 1e4))
        throw InputError("", "--sh-radius", "must be in (0, 10000] delta_ref");
    if (!(p.step >= 1.0 / 64 && p.step <= 1e4)) throw InputError("", "--sh-step", "must be in [1/64, 10000] delta_ref");
    if (p.radius / p.step > 1e5) throw InputError("", "--sh-step", "more than 100000 steps per ray");
    if (p.directions < 1 || p.directions > 4096) throw InputError("", "--sh-directions", "must be 1 to 4096");
    if (p.spacing < 1 || p.spacing > 8 || (p.spacing & (p.spacing - 1)) != 0)
        throw InputError("", "--sh-spacing", "must be 1, 2, 4 or 8 voxels");
    if (p.bits != 8 && p.bits != 16) throw InputError("", "--sh-precision", "must be 8 or 16 bits");
}

namespace {

SlotCacheFormat cacheFormat(const ShParams& p) {
    return {p.bits == 8 ? VK_FORMAT_R8G8B8A8_SNORM : VK_FORMAT_R16G16B16A16_SNORM, (p.bands * p.bands + 3) / 4, p.spacing};
}

// What the coefficients depend on (not the lights, not which one shades).
bool sameVisibility(const ShParams& a, const ShParams& b) {
    return a.bands == b.bands && a.radius == b.radius && a.step == b.step && a.directions == b.directions &&
           a.spacing == b.spacing && a.bits == b.bits;
}

const double kScale = std::sqrt(4 * std::numbers::pi);  // |V_k| <= sqrt(4π) for V in [0, 1]

class ShCache final : public Cache {
public:
    double update(const VolumeOnDevice& v, const TechniqueParams& tp) override {
        passes_.clear();
        const ShParams& p = tp.sh;
        validate(p);
        const uint32_t B = v.volume->volumeDims.w;
        if (p.radius > B)
            throw InputError("", "--sh-radius", "must be at most the brick size (" + std::to_string(B) + " delta_ref)");
        if (p.spacing >= B) throw InputError("", "--sh-spacing", "must be less than the brick size (" + std::to_string(B) + ")");
        const auto t0 = std::chrono::steady_clock::now();
        const SlotCacheFormat fmt = cacheFormat(p);
        local_.setFormat(fmt);
        global_.setFormat(fmt);
        local_.fit(v);
        global_.fit(v);
        if (!sameVisibility(p, params_)) {
            local_.invalidate();
            global_.invalidate();
            refinements_.clear();
        }
        const bool refinement = !refinements_.empty();
        uint32_t directions = p.directions;
        if (refinement) {
            // A refinement: every slot again with the next count of directions.
            local_.invalidate();
            global_.invalidate();
            directions = refinements_.front();
            refinements_.erase(refinements_.begin());
        }
        params_ = p;
        grid_.grid = {p.spacing, local_.texelEdge(*v.pool), fmt.layers, p.bands * p.bands};
        grid_.scale = {float(kScale), 0, 0, 0};
        projectLights(v, p, tp.environment);

        auto localTodo = local_.stale(*v.pool);
        if (!localTodo.empty()) global_.invalidate();  // a new brick changes the chains through it
        if (localTodo.empty() && global_.stale(*v.pool).empty()) return 0;
        // What the cache file holds under these parameters needs no pass (the
        // local coefficients are loaded too: a global one not on file chains them).
        char key[160];
        std::snprintf(key, sizeof key, "sh bands %u radius %.17g step %.17g directions %u", p.bands, p.radius, p.step,
                      p.directions);
        localTodo = local_.load(v, localTodo, key, tp.keepCacheValues);
        const auto globalTodo = global_.load(v, global_.stale(*v.pool), key, tp.keepCacheValues);
        if (localTodo.empty() && globalTodo.empty()) {
            refinements_.clear();  // the file held the last count's values
            return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        }
        // A whole new cache (a new transfer function or parameter), with
        // --sh-progressive: first from a quarter of the directions or fewer,
        // each count a spherical Fibonacci set of its own, 4x the count in each
        // frame after (lao's schedule); the first versions are not kept in the cache file.
        if (!refinement && p.progressive && directions >= 4 && localTodo.size() == v.pool->resident()) {
            auto counts = progressiveDirections(directions);
            directions = counts.front();
            refinements_.assign(counts.begin() + 1, counts.end());
        }
        const std::string fileKey = refinements_.empty() ? std::string(key) : std::string();

        const double deltaRef = v.volume->march.w, R = p.radius * deltaRef, dt = p.step * deltaRef;
        std::vector<gpu::ShDirection> dirs;
        for (const glm::dvec3& w : fibonacciDirections(directions)) {
            gpu::ShDirection d{};
            d.index = toIndex(*v.volume, w);
            const sh::Coefficients y = sh::basis(w);
            for (uint32_t k = 0; k < p.bands * p.bands; ++k) (&d.basis[k / 4].x)[k % 4] = float(y[k]);
            dirs.push_back(d);
        }
        gpu::Buffer dirBuf(*v.ctx, dirs.size() * sizeof(gpu::ShDirection), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT,
                           gpu::MemoryUse::Device, gpu::kPassParameters);
        dirBuf.upload(std::as_bytes(std::span(dirs)));
        const std::vector<uint32_t> spec = {passBlends(v) ? 1u : 0u, fmt.layers};
        std::vector<gpu::BindingSpec> own = {{10, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER}, {12, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER}};
        for (uint32_t b = 15; b <= 18; ++b) own.push_back({b, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER});
        gpu::ComputePipeline& pass = v.pipelines->get(*v.ctx, "sh_visibility", slotPassBindings(own), spec);
        pass.bind(12, dirBuf);
        for (uint32_t l = 0; l < 4; ++l) pass.bind(15 + l, local_.image(std::min(l, fmt.layers - 1)));
        // An invocation computes a texel: the local pass's rays of R / dt
        // steps, the global pass's of R each to the box's exit (its diagonal
        // in delta_ref), the local cache's texel at each step, no blend.
        const auto& info = v.store->info();
        double diagonal = 0;
        for (int a = 0; a < 3; ++a) diagonal += std::pow(double(info.dims[a]) * info.spacing[a], 2.0);
        diagonal = std::sqrt(diagonal) / std::min({info.spacing[0], info.spacing[1], info.spacing[2]});
        refusePastLoopLimit(v, 1, directions, uint64_t(std::ceil(R / dt - 1e-9)), true, "--sh-directions",
                            "a longer --sh-step");
        refusePastLoopLimit(v, 1, directions, uint64_t(std::ceil(diagonal / p.radius)) + 1, false, "--sh-directions",
                            "a larger --sh-radius");
        auto run = [&](SlotCache& cache, uint32_t mode, const std::vector<uint32_t>& todo) {
            gpu::ShPassParams sp{};
            sp.cache = grid_;
            sp.ray = {float(R), float(dt), float(deltaRef), float(4 * std::numbers::pi / directions)};
            sp.count = {directions, uint32_t(std::ceil(R / dt - 1e-9)), mode, p.bits};
            gpu::Buffer paramBuf(*v.ctx, sizeof(sp), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device, gpu::kPassParameters);
            paramBuf.upload(std::as_bytes(std::span(&sp, 1)));
            pass.bind(10, paramBuf);
            if (!todo.empty())
                passes_.push_back({mode == gpu::kShLocal ? "local" : "global",
                                   cache.compute(v, pass, todo, tp.keepCacheValues, fileKey)});
        };
        if (!localTodo.empty()) run(local_, gpu::kShLocal, localTodo);
        run(global_, gpu::kShGlobal, globalTodo);
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }

    void bind(gpu::ComputePipeline& pipe) const override {
        const SlotCache& c = params_.global ? global_ : local_;
        const uint32_t layers = c.format().layers;
        for (uint32_t l = 0; l < 4; ++l) pipe.bind(9 + l, c.image(std::min(l, layers - 1)));
        pipe.bind(14, *lightBuf_);
    }
    uint64_t bytes() const override { return local_.bytes() + global_.bytes(); }
    uint64_t bricks() const override { return (params_.global ? global_ : local_).bricks(); }
    bool refining() const override { return !refinements_.empty(); }
    std::vector<std::pair<std::string, double>> figures() const override {
        return {{"bricks_loaded", double(local_.loaded() + global_.loaded())},
                {"bricks_computed", double(local_.computedBricks() + global_.computedBricks())}};
    }
    std::vector<float> values(uint32_t slot) const override {
        std::vector<float> c = (params_.global ? global_ : local_).values(slot);
        for (float& x : c) x *= float(kScale);
        return c;
    }

private:
    // L_k / 4π per channel: the environment (ka E) and every directional light
    // (a delta of irradiance 4π Ll towards w_l, as path's lights; a cone
    // light spreads it evenly over its cone, which scales band l by
    // capBandFactors). Point and sphere lights are evaluated per sample in the shader.
    void projectLights(const VolumeOnDevice& v, const ShParams& p, const std::shared_ptr<const sh::Environment>& environment) {
        if (environment && environment != projected_) {  // once per map
            projected_ = environment;
            envCoefficients_ = sh::project(*environment);
        }
        const double ka = v.volume->material.x;
        const glm::dvec3 La(v.volume->ambient.x, v.volume->ambient.y, v.volume->ambient.z);
        gpu::ShLightParams lp{};
        lp.cache = grid_;
        std::array<glm::dvec3, sh::kMaxCoefficients> L{};
        for (uint32_t k = 0; k < sh::kMaxCoefficients; ++k)
            L[k] = environment ? glm::dvec3(envCoefficients_[0][k], envCoefficients_[1][k], envCoefficients_[2][k])
                                 : glm::dvec3(0.0);
        if (!environment) L[0] = ka * La * kScale;  // uniform ka La (the others' ambient light): ∫ ka La Y_0 dω = ka La sqrt(4π)
        for (const Light& l : *v.lights) {
            if (l.kind != Light::Kind::Directional) continue;
            const sh::Coefficients y = sh::basis(-glm::normalize(l.vector));
            const auto f = sh::capBandFactors(std::cos(l.spread));  // 1 for a delta
            for (uint32_t k = 0; k < sh::kMaxCoefficients; ++k)
                L[k] += 4 * std::numbers::pi * l.color * (f[sh::bandOf(k)] * y[k]);
        }
        for (uint32_t k = 0; k < sh::kMaxCoefficients; ++k) {
            const glm::dvec3 c = k < p.bands * p.bands ? L[k] / (4 * std::numbers::pi) : glm::dvec3(0.0);
            (&lp.red[k / 4].x)[k % 4] = float(c.x);
            (&lp.green[k / 4].x)[k % 4] = float(c.y);
            (&lp.blue[k / 4].x)[k % 4] = float(c.z);
        }
        if (!lightBuf_) lightBuf_ = std::make_unique<gpu::Buffer>(*v.ctx, sizeof(lp), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device, gpu::kPassParameters);
        lightBuf_->upload(std::as_bytes(std::span(&lp, 1)));
    }

    SlotCache local_{"sh local cache"}, global_{"sh global cache"};
    ShParams params_;
    // --sh-progressive: the direction counts of the refinements still to
    // come (progressiveDirections); empty: the caches hold their parameters' values.
    std::vector<uint32_t> refinements_;
    gpu::ShGrid grid_{};
    std::shared_ptr<const sh::Environment> projected_;  // the map envCoefficients_ holds
    std::array<sh::Coefficients, 3> envCoefficients_{};
    std::unique_ptr<gpu::Buffer> lightBuf_;
};

class SphericalHarmonics final : public Technique {
public:
    std::string_view name() const override { return "sh"; }
    std::string_view description() const override {
        return "spherical-harmonic visibility (Kronander et al. 2012): local and global visibility in 2-4 SH bands, "
               "lit by an environment and directional or point lights without a visibility update";
    }
    bool usesLights() const override { return true; }
    bool takesAreaLights() const override { return true; }
    std::string_view defaultEnvironment() const override { return "sky"; }  // the paper's setting
    std::vector<gpu::BindingSpec> extraBindings() const override {
        std::vector<gpu::BindingSpec> b;
        for (uint32_t i = 9; i <= 12; ++i) b.push_back({i, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER});
        b.push_back({14, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER});
        return b;
    }
    std::unique_ptr<Cache> makeCache() const override { return std::make_unique<ShCache>(); }
    uint32_t refinementFrames(const TechniqueParams& tp) const override {
        return tp.sh.progressive ? uint32_t(progressiveDirections(tp.sh.directions).size()) : 1;
    }
    std::vector<uint32_t> specialization(const TechniqueParams& tp, size_t) const override {
        return {cacheFormat(tp.sh).layers};
    }
    double cacheBytesPerVoxel(const TechniqueParams& tp, uint32_t brickSize) const override {
        return 2 * cacheFormat(tp.sh).bytesPerSlotVoxel(brickSize);  // local and global
    }
    /// No directional light unless given: the environment lights the volume.
    std::vector<Light> defaultLights(const glm::dvec3&) const override { return {}; }
};

}  // namespace

const Technique& shTechnique() {
    static const SphericalHarmonics t;
    return t;
}

}  // namespace svi::illumination
