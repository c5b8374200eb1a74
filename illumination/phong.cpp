// phong: gradient-based Blinn-Phong (Levoy 1988; survey eq. 7-10).
//
//   s(x) = c(x) * ( La ka + sum_l Ll ( kd max(n.wi, 0) + ks max(n.h, 0)^shininess ) )
//
// n = -grad alpha(f(x)) / |grad alpha(f(x))| (the gradient of the opacity the
// transfer function assigns, by central differences of 2^level level-0 voxels;
// it points from opaque to clear); wi towards the light (directional: minus
// the direction light travels; point: towards its position); h the normalised
// half vector of wi and wo. Where |grad alpha| * delta_ref <= 1e-4 there is no
// normal and only the ambient term remains. No shadows: local illumination.
//
// Where the gradient is taken (--phong-gradient, PhongParams): at every
// sample (six opacity lookups per sample), or at the voxel centres, once per
// resident brick, into a cache the frame interpolates trilinearly (one
// cell's fetch per sample; VTK's fixed-point mapper keeps its normals per
// voxel the same way). The cache holds the central differences d, not yet
// divided by 2h nor mapped to world space, so each lies in [-1, 1], packed
// as the code 32767 (1 + d), and the voxel's atlas code beside them (R16G16B16A16_UNORM,
// 8 bytes per slot voxel): the frame reads the data value from the same
// fetch, not from the atlas. Only the texels a visible sample reads are
// computed. It follows the pool like lao's (a new
// transfer function or level is a new pool). It is not kept in the cache
// file: the pass is short, and at 8 bytes a voxel it would be the file's
// largest section.
//
// Parameters: --light (any number; default one headlight), --material
// ka,kd,ks,shininess, --phong-gradient sample|voxel.
// GPU side: shaders/techniques/phong.glsl (same constants) and shaders/gradient_update.comp.
#include <chrono>

#include "gpu/pipeline.h"
#include "illumination/slot_cache.h"
#include "illumination/technique.h"
#include "streaming/brick_pool.h"

namespace svi::illumination {

namespace {
class GradientCache final : public Cache {
public:
    double update(const VolumeOnDevice& v, const TechniqueParams& tp) override {
        passes_.clear();
        if (!tp.phong.voxelGradient) {
            cache_ = SlotCache(kOwner, kFormat);  // sample mode: nothing held
            placeholder_ = v.atlas;
            return 0;
        }
        placeholder_ = nullptr;
        const auto t0 = std::chrono::steady_clock::now();
        // A voxel's differences reach h level-0 voxels beyond it, and the
        // slot's apron and trilinear cell one voxel of its level each.
        cache_.setReach(uint32_t(v.volume->march.z), 2);
        cache_.fit(v);
        const auto todo = cache_.stale(*v.pool);
        if (todo.empty()) return 0;
        const auto spec = slotPassSpecialization(v, true, true, true);
        gpu::ComputePipeline& pass = v.pipelines->get(*v.ctx, "gradient_update", slotPassBindings({}), spec);
        passes_ = {{"gradients", cache_.compute(v, pass, todo, tp.keepCacheValues)}};
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    // The frame shader's binding 9 is in its interface whichever mode it
    // was specialised for (a branch on a constant still uses it
    // statically), so sample mode binds the atlas there, never read.
    void bind(gpu::ComputePipeline& pipe) const override { pipe.bind(9, placeholder_ ? *placeholder_ : cache_.image()); }
    uint64_t bytes() const override { return cache_.bytes(); }
    uint64_t bricks() const override { return cache_.bricks(); }
    std::vector<float> values(uint32_t slot) const override { return cache_.values(slot); }

private:
    static constexpr const char* kOwner = "phong gradient cache";
    static constexpr SlotCacheFormat kFormat{VK_FORMAT_R16G16B16A16_UNORM};
    SlotCache cache_{kOwner, kFormat};
    const gpu::Image* placeholder_ = nullptr;
};

class BlinnPhong final : public Technique {
public:
    std::string_view name() const override { return "phong"; }
    std::string_view description() const override {
        return "gradient-based Blinn-Phong (Levoy 1988): ambient + diffuse + specular, directional and point lights";
    }
    bool usesLights() const override { return true; }
    std::vector<uint32_t> specialization(const TechniqueParams& tp, size_t) const override {
        return {tp.phong.voxelGradient ? 1u : 0u};
    }
    std::vector<gpu::BindingSpec> extraBindings() const override {
        return {{9, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER}};
    }
    std::unique_ptr<Cache> makeCache() const override { return std::make_unique<GradientCache>(); }
    double cacheBytesPerVoxel(const TechniqueParams& tp, uint32_t) const override { return tp.phong.voxelGradient ? 8 : 0; }
};
}  // namespace

const Technique& phongTechnique() {
    static const BlinnPhong t;
    return t;
}

}  // namespace svi::illumination
