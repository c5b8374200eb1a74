// The illumination technique interface. One technique per file in this
// folder, one registration line in registry.cpp; the GPU side of each is
// shaders/techniques/<name>.glsl, whose shade() the ray-cast template calls
// for every sample with non-zero opacity.
//
// A technique's accuracy is checked against the brute-force reference of
// tests/reference/, which is written from docs/rendering.md and shares no
// code with this folder: a formula wrong here cannot cancel there.
#pragma once

#include <cstdint>
#include <functional>
#include <glm/vec3.hpp>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "illumination/light.h"

namespace svi::gpu {
class Context;
class Buffer;
class Image;
class ComputePipeline;
class Pipelines;
struct BindingSpec;
struct FrameParams;
}  // namespace svi::gpu
namespace svi::sparse {
class Store;
struct StoreInfo;
}
namespace svi::streaming {
struct AtlasEncoding;
class BrickPool;
class HostCache;
class MemoryBudget;
}  // namespace svi::streaming

namespace svi::illumination {
namespace sh {
struct Environment;
}
class CacheFile;

/// Local ambient occlusion (lao.cpp): the neighbourhood's radius R and the
/// offset a in units of delta_ref, the number of directions, the step in
/// units of delta_ref, the light-contribution form, and whether a whole
/// new cache comes first with a quarter of the directions (refined with
/// all of them in the next frame).
struct AoParams {
    double radius = 4, offset = 0.5, step = 1;
    uint32_t directions = 16;
    bool dirac = false;  // false: volumetric g_A = 1 / (R - a)
    bool progressive = false;
    uint32_t spacing = 1;  // cache texel spacing in voxels of the brick's level: 1, 2, 4 or 8, below the brick size
    /// The far zone (0: none): beyond `far` (in (offset, radius)) the rays
    /// sample store level farLevel, whole, in steps 2^farLevel times longer.
    double far = 0;
    uint32_t farLevel = 1;
    bool operator==(const AoParams&) const = default;
};

/// Throws InputError naming the option (--ao-radius, ...) for values outside their ranges.
void validate(const AoParams&);

/// Piecewise integration (pwi.cpp): the segment length L and the step of
/// its rays, in units of delta_ref (L at most the brick size), and the
/// weight of the first-order in-scattering (0: none, and no cache for it).
struct PwiParams {
    double segment = 8, step = 0.5, scatter = 0;
    bool operator==(const PwiParams&) const = default;
};
void validate(const PwiParams&);

/// Path tracing (path.cpp): samples per pixel, scattering events per path
/// at most, the seed of the random numbers (a seed gives the same image bit
/// for bit).
struct PathParams {
    uint32_t spp = 64, bounces = 8, seed = 0;
    bool operator==(const PathParams&) const = default;
};
void validate(const PathParams&);
/// Throws InputError naming --phase-g unless g is in (-0.99, 0.99).
void validatePhaseG(double g);

/// Spherical-harmonic visibility (sh.cpp): bands (2 to 4: 4 to 16
/// coefficients), the local neighbourhood's radius R and the step of its
/// rays in units of delta_ref (R at most the brick size), the number of
/// directions, the cache's texel spacing in slot voxels (1, 2, 4, 8), its
/// bits per coefficient (8 or 16, snorm), which visibility shades (global:
/// to the volume's boundary; local: to R), and whether a whole new cache
/// comes first from a quarter of the directions (refined with all of them
/// in the next frame, as lao's --ao-progressive).
struct ShParams {
    uint32_t bands = 3;
    double radius = 8, step = 1;
    uint32_t directions = 64, spacing = 4, bits = 16;
    bool global = true;
    bool progressive = false;
    bool operator==(const ShParams&) const = default;
};
void validate(const ShParams&);

/// Blinn-Phong (phong.cpp): where the opacity gradient is taken. false: by
/// central differences at every sample (six lookups); true: the same
/// differences at the voxel centres, computed once per resident brick into
/// a cache and interpolated trilinearly at the sample (one cell's fetch).
struct PhongParams {
    bool voxelGradient = false;
    bool operator==(const PhongParams&) const = default;
};

/// The parameters of every technique, one member per technique that has any.
struct TechniqueParams {
    PhongParams phong;
    AoParams ao;
    PwiParams pwi;
    PathParams path;
    ShParams sh;
    /// The medium's Henyey-Greenstein phase parameter g (0: isotropic), of
    /// the techniques that scatter light (path, pwi); --phase-g.
    double phaseG = 0;
    /// The environment light of sh and path, a lat-long map (null: the
    /// uniform radiance ka La, the others' ambient light).
    std::shared_ptr<const sh::Environment> environment;
    /// Keep a host copy of every cache brick computed (tests read it back
    /// through Cache::values).
    bool keepCacheValues = false;
};

/// What a technique's update passes see of the volume on the device: the
/// pool's atlas, page table and request buffer, the transfer-function table,
/// the frame parameters with the volume's fields filled in (geometry too), which brick sits
/// in which slot, and the ledger its caches reserve their bytes in.
struct VolumeOnDevice {
    gpu::Context* ctx = nullptr;
    /// The renderer's compute pipelines, kept across frames and pools: a
    /// pass takes its pipeline from here (gpu::Pipelines::get).
    gpu::Pipelines* pipelines = nullptr;
    const gpu::Image* atlas = nullptr;
    const gpu::Image* tfTable = nullptr;
    const gpu::Buffer* pageTable = nullptr;
    const gpu::Buffer* requests = nullptr;
    const gpu::Buffer* occupancy = nullptr;  // per slot, its sub-blocks' visibility (streaming::DevicePool::occupancy)
    const gpu::FrameParams* volume = nullptr;
    const streaming::BrickPool* pool = nullptr;
    /// Whether the pool streams (its page table changes between frames).
    /// Not pool->streaming(): every pool, resident ones too, has targets.
    bool streaming = false;
    streaming::MemoryBudget* memory = nullptr;
    /// The host's ledger (--memory), for what a pass holds on the host: the
    /// same as `memory` on a CPU device (lavapipe), not on a GPU.
    streaming::MemoryBudget* hostMemory = nullptr;
    /// The shaders' values are the data values divided by this power of two
    /// (the transfer-function table's coordinate and frame.decode take them so).
    double valueUnit = 1;
    /// How the atlas encodes data values (streaming::DevicePool::encoding).
    const streaming::AtlasEncoding* encoding = nullptr;
    /// The pool's host brick cache (a pass walking the store through it
    /// shares its capacity; null: the pass makes one of its own).
    streaming::HostCache* hostCache = nullptr;
    const std::vector<Light>* lights = nullptr;  // the frame's lights (after defaults)
    const sparse::Store* store = nullptr;
    /// Largest opacity the ray caster's transfer-function table gives any
    /// value in [lo, hi] (a bound: table cells and decoding included).
    std::function<double(double, double)> maxOpacity;
    std::function<double(double)> opacity;  // the transfer function's opacity at a data value
    /// Where caches keep their bricks between runs (null: nowhere; cache_file.h),
    /// the store's digest, and as text the inputs besides the store and a
    /// technique's parameters that every cache's values depend on: the
    /// transfer-function table's digest and the atlas encoding.
    CacheFile* cacheFile = nullptr;
    uint64_t storeDigest = 0;
    std::string volumeKey;
};

/// A technique's illumination cache for one volume.
class Cache {
public:
    virtual ~Cache() = default;
    /// Brings the cache up to date with the pool and the parameters (update
    /// passes on the device); returns the seconds spent, 0 when it was.
    virtual double update(const VolumeOnDevice&, const TechniqueParams&) = 0;
    /// Binds the cache to the ray caster's pipeline.
    virtual void bind(gpu::ComputePipeline&) const = 0;
    virtual uint64_t bytes() const = 0;
    virtual uint64_t bricks() const = 0;  // slots holding an up-to-date cache brick
    /// The values of a slot's (B+2)^3 voxels (x fastest, apron included) as
    /// computed, when TechniqueParams::keepCacheValues was set; else empty.
    virtual std::vector<float> values(uint32_t /*slot*/) const { return {}; }
    /// Figures about the cache worth reporting (name, value), e.g. path's
    /// majorant tightness.
    virtual std::vector<std::pair<std::string, double>> figures() const { return {}; }
    /// The seconds each update pass took in the last update, by pass (lao:
    /// "ao"; pwi: "segments", "chains", or in a streaming pool "sweep"; sh:
    /// "local", "global"; phong:
    /// "gradients"; path: "majorants", on the host): none when the cache
    /// was up to date or came from the cache file. What update() returns
    /// beyond their sum is bookkeeping and file loads.
    std::vector<std::pair<std::string, double>> passSeconds() const { return passes_; }
    /// Whether the cache holds a coarse first version that the next update
    /// refines (a frame on it is not converged).
    virtual bool refining() const { return false; }

protected:
    std::vector<std::pair<std::string, double>> passes_;  // the last update's (passSeconds); update() sets it
};

class Technique {
public:
    virtual ~Technique() = default;
    virtual std::string_view name() const = 0;
    virtual std::string_view description() const = 0;
    /// The embedded SPIR-V module of the frame shader: the ray caster with
    /// this technique's shade(), unless the technique has its own.
    virtual std::string shaderName() const { return "raycast_" + std::string(name()); }
    virtual bool usesLights() const = 0;
    /// Whether the technique shades with area lights (Light::spread > 0:
    /// cone and sphere lights); the others refuse them (checkLights).
    virtual bool takesAreaLights() const { return false; }
    /// The environment (--env) a frame takes when none is given: "sky" or
    /// "uniform"; empty for techniques that take no environment.
    virtual std::string_view defaultEnvironment() const { return {}; }
    /// Bindings of the ray-cast pipeline beyond the common ones (the cache's).
    virtual std::vector<gpu::BindingSpec> extraBindings() const;
    /// Values of the frame shader's specialisation constants 1, 2, ... (0 is
    /// the renderer's: whether samples blend across levels), for a frame
    /// with `lights` lights.
    virtual std::vector<uint32_t> specialization(const TechniqueParams&, size_t /*lights*/) const { return {}; }
    /// A new, empty cache for one volume; null for techniques without one.
    virtual std::unique_ptr<Cache> makeCache() const { return nullptr; }
    /// Bytes per atlas voxel the cache needs beside the atlas (for sizing the
    /// pool; fractional where the cache is coarser than the atlas).
    virtual double cacheBytesPerVoxel(const TechniqueParams&, uint32_t /*brickSize*/) const { return 0; }
    /// Bytes the cache needs whatever the pool's size (lao's far field, while
    /// it is built; pwi's light sweep in a streaming pool): held back from
    /// the pool like the frame's buffers.
    virtual uint64_t cacheFixedBytes(const TechniqueParams&, const sparse::StoreInfo&, bool /*streaming*/) const {
        return 0;
    }
    /// The lights of a frame that gives none (usesLights() techniques):
    /// one headlight along `view` (the unit view direction).
    virtual std::vector<Light> defaultLights(const glm::dvec3& view) const;
    /// Dispatches per band of rows that one frame takes (FrameParams::tile
    /// z and w: this pass, of how many); the shader accumulates into the
    /// output. Lavapipe ends every loop of a shader invocation once the
    /// invocation has run 65535 loop iterations in all (gallivm's
    /// LP_MAX_TGSI_LOOP_ITERATIONS), silently: a technique whose pixels
    /// loop longer than that splits its work into passes. (The ray caster
    /// needs none: its rays pause at the limit and the renderer dispatches
    /// again, shaders/raycast.glsl.)
    virtual uint32_t framePasses(const TechniqueParams&) const { return 1; }
    /// Frames a resident render takes until its cache is final: more than 1
    /// where a progressive cache refines over frames (lao's and sh's).
    virtual uint32_t refinementFrames(const TechniqueParams&) const { return 1; }
};

/// Throws InputError naming --light when `technique` cannot shade one of `lights`.
void checkLights(const Technique& technique, const std::vector<Light>& lights);

/// All techniques, in registry order.
const std::vector<const Technique*>& techniques();
/// The technique called `name`; throws InputError listing the valid names.
const Technique& findTechnique(std::string_view name, const std::string& field = "--technique");
std::string techniqueNames();  // "ea, phong, lao, pwi, path, sh"

// Registration: one function per technique file.
const Technique& eaTechnique();
const Technique& phongTechnique();
const Technique& laoTechnique();
const Technique& pwiTechnique();
const Technique& pathTechnique();
const Technique& shTechnique();

}  // namespace svi::illumination
