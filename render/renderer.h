// Renderer: one ray-cast frame on the device. The volume (a streaming::DevicePool for one
// store and transfer function) is prepared once; frames with other cameras,
// lights or techniques reuse it. docs/rendering.md describes the model.
#pragma once

#include <array>
#include <functional>
#include <cstdint>
#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "gpu/context.h"
#include "gpu/image.h"
#include "gpu/pipeline.h"
#include "illumination/light.h"
#include "illumination/technique.h"
#include "render/camera.h"
#include "render/transfer_function.h"
#include "sparse/store.h"
#include "streaming/device_pool.h"

namespace svi::gpu {
struct FrameParams;
class ComputePipeline;
}  // namespace svi::gpu

namespace svi::render {

struct FrameSettings {
    const illumination::Technique* technique = &illumination::eaTechnique();
    Camera camera;
    uint32_t width = 512, height = 512;
    double stepVoxels = 0.5;              // march step in units of delta_ref
    double terminateBelow = 1e-4;         // transmittance at which a ray stops (0: never)
    std::vector<illumination::Light> lights;  // phong: none given -> one headlight
    illumination::Material material;
    glm::dvec3 ambient{1, 1, 1};
    glm::dvec3 background{0, 0, 0};       // for the PNG composite; the EXR keeps alpha
    illumination::TechniqueParams params; // of the techniques that have any (lao, pwi)
    uint32_t maxTileRows = 0;             // rows per band at most (0: what the output binding holds)
    /// Level of detail (--lod-tolerance; streaming::LodRequest::tolerance):
    /// the fraction of the transfer function's distortion, as the store's
    /// histograms and the screen footprints predict it, that the selected
    /// cut may leave unrefined. 0: every visible brick at the pool's level
    /// (resident) or as fine as the budget holds (streaming). Resident, a
    /// new tolerance or view loads the pool anew.
    double lodTolerance = 0;
};

struct FrameResult {
    uint32_t width = 0, height = 0;
    std::vector<float> rgba;          // premultiplied linear RGB, alpha = 1 - T; row 0 top
    std::vector<uint32_t> samples;    // samples taken per pixel
    uint64_t samplesTotal = 0;
    double frameSeconds = 0;          // submit to completion of the ray-cast dispatch
    uint32_t passes = 0;              // dispatches per band of rows: path's batches, or the ray caster's
                                      // passes past rays paused at lavapipe's loop limit (raycast.glsl)
    double uploadSeconds = 0;         // building and uploading the pool (once per volume)
    uint64_t bricksResident = 0;
    uint64_t deviceBytes = 0;
    uint32_t level = 0;
    std::string device, technique;
    streaming::FrameFeedback feedback; // what the rays asked for and what was loaded after the frame
    double serviceSeconds = 0;        // reading the requests and loading after the frame
    double updateSeconds = 0;         // the technique's cache update passes before this frame
    uint64_t cacheBytes = 0, cacheBricks = 0;  // the technique's cache (lao)
    bool cacheRefining = false;  // the cache is a coarse first version (lao --ao-progressive)
    std::vector<std::pair<std::string, double>> cacheFigures;  // Cache::figures()
    std::vector<std::pair<std::string, double>> cachePassSeconds;  // Cache::passSeconds(): this frame's update, by pass
    // renderConverged(): frames rendered, whether the last one needed nothing
    // it did not have, and seconds from the first submit to each milestone.
    uint32_t frames = 1;
    bool converged = false;
    double firstFrameSeconds = 0, totalSeconds = 0;
};

/// World-space geometry of a store's level 0, shared with the CPU reference.
/// The voxel cells fill the index box [indexMin, indexMax] = [-1/2, dims - 1/2];
/// world = origin + indexToWorld * index, so in world they fill a
/// parallelepiped (a box when the axes are the identity). The ray caster
/// takes each ray into index space once (worldToIndex) and marches there
/// with t in world units.
struct VolumeGeometry {
    glm::dmat3 indexToWorld{1.0};     // A: column a = axes[a] * spacing[a]
    glm::dmat3 worldToIndex{1.0};     // A^-1
    glm::dmat3 gradientToWorld{1.0};  // A^-T: an index-space gradient to world units
    glm::dvec3 origin{0.0};           // world centre of voxel (0,0,0)
    glm::dvec3 indexMin{-0.5}, indexMax{0.5};
    glm::dvec3 boxMin, boxMax;        // world bounding box of the parallelepiped (camera framing)
    double deltaRef = 1;              // smallest spacing

    glm::dvec3 toIndex(const glm::dvec3& world) const { return worldToIndex * (world - origin); }
    glm::dvec3 toWorld(const glm::dvec3& index) const { return origin + indexToWorld * index; }
};
VolumeGeometry geometryOf(const sparse::StoreInfo&);

/// The view a frame's level-of-detail selection is for (its screen footprints).
streaming::LodView lodViewOf(const FrameSettings&);

/// The lights a frame uses: the given ones, or for lit techniques without any,
/// one directional headlight along the view direction.
std::vector<illumination::Light> effectiveLights(const FrameSettings&);

/// Ledger bytes a pool must leave free for a width x height frame
/// (streaming::PoolOptions::reserveBytes): the frame's buffers, which render() reserves
/// while they live (24 B per pixel on the device, 20 on the host), and
/// gpu::kPassParameterBytes for the transfer-function table (reserved) and
/// the pass parameters (which no reservation holds).
uint64_t frameReserveBytes(uint32_t width, uint32_t height);

class Renderer {
public:
    explicit Renderer(gpu::Context& ctx);
    ~Renderer();
    Renderer(const Renderer&) = delete;
    Renderer& operator=(const Renderer&) = delete;

    /// Builds the device pool for `store` under `tf`. A resident pool with
    /// options.lodTolerance and lodView holds that cut; a frame with another
    /// FrameSettings::lodTolerance or view builds it anew.
    void setVolume(const sparse::Store& store, const TransferFunction& tf, const streaming::PoolOptions& options = {});
    /// Renders one frame, then (streaming) loads what its rays asked for.
    /// Throws InputError for bad settings, VulkanFailure on device errors,
    /// streaming::BudgetError when the frame's buffers do not fit the ledger.
    FrameResult render(const FrameSettings& settings);
    /// The cache `technique` keeps for the current volume (after a frame with it), or null.
    const illumination::Cache* cache(const illumination::Technique& technique) const {
        auto it = caches_.find(&technique);
        return it == caches_.end() ? nullptr : it->second.get();
    }
    /// Renders frames until one finds every brick its rays entered at its
    /// selected level (converged: nothing was loaded after it, so it is the
    /// final image) or maxFrames were rendered; returns the last frame.
    /// Every frame is complete (coarser stand-ins where bricks are missing).
    FrameResult renderConverged(const FrameSettings& settings, uint32_t maxFrames,
                                const std::function<void(const FrameResult&)>& onFrame = {});
    /// The data value the ray caster samples at each level-0 index position
    /// with the pool as it is now (sampleVolume in shaders/common.glsl:
    /// the resident slots, blended across bricks of different levels), NaN
    /// where the brick there is invisible or not resident. For tests and
    /// diagnostics of the sampled field.
    std::vector<float> probe(std::span<const glm::vec3> indexPositions);
    streaming::DevicePool& pool() { return *pool_; }
    /// Caches keep their bricks in `file` between runs (illumination/cache_file.h;
    /// null: they are not kept). Not owned; the caller commits it.
    void setCacheFile(illumination::CacheFile* file) { cacheFile_ = file; }

private:
    gpu::Context& ctx_;
    const sparse::Store* store_ = nullptr;
    TransferFunction tf_;
    std::unique_ptr<streaming::DevicePool> pool_;
    /// The transfer function as a table (shaders/shared/frame_params.h:
    /// kTfTableSize), sampled with linear filtering; built with the pool.
    gpu::Image tfTable_;
    streaming::Reservation tfTableBytes_;
    double tfLo_ = 0, tfHi_ = 0;  // data values of the table's first and last entries
    double valueUnit_ = 1;        // the shaders' values are data values / this power of two (setVolume)
    /// A frame's device buffers (parameters, lights, one band of colour,
    /// sample counts and the ray caster's paused rays, raycast.glsl), kept
    /// between frames of one band size and accounted in the pool's ledger
    /// while they live: making them anew cost a repeated 1024^2 frame about
    /// 15 ms on lavapipe. The pool leaves room for them (frameReserveBytes);
    /// setVolume drops them with the pool whose ledger holds them.
    struct FrameBuffers {
        gpu::Buffer params, lights, out, samples, rayState;
        streaming::Reservation bytes;
        uint64_t tilePixels = 0;
        size_t lightCount = 0;
    };
    std::optional<FrameBuffers> frame_;
    FrameBuffers& frameBuffers(uint64_t tilePixels, size_t lights);
    /// FrameParams members that describe the volume and the pool.
    void volumeParams(gpu::FrameParams& fp) const;
    /// The pipeline of `shader` with these constants, built on first use;
    /// `blend`: the value of kInterblockBlend (shaders/common.glsl),
    /// `constants` those of the technique (Technique::specialization).
    gpu::ComputePipeline& pipeline(const std::string& shader, std::vector<uint32_t> storageBindings, bool blend,
                                   const std::vector<gpu::BindingSpec>& extra = {},
                                   const std::vector<uint32_t>& constants = {});

    std::string selectedView_;  // streaming: the view (and tolerance) the pool's level selection is for
    // setVolume's, without the cut: a resident pool rebuilt for a cut starts from them.
    streaming::PoolOptions poolOptions_;
    double cutTolerance_ = 0;   // resident: the cut the pool holds (streaming::PoolOptions::lodTolerance, lodView)
    std::optional<streaming::LodView> cutView_;
    gpu::Pipelines pipelines_;  // every pipeline made, the frames' and the cache passes', kept across pools
    // Per technique with a cache, for the current volume.
    std::map<const illumination::Technique*, std::unique_ptr<illumination::Cache>> caches_;
    illumination::CacheFile* cacheFile_ = nullptr;
    // The cache file's keys: the store's digest (computed on the first
    // frame with a cache file) and the table and encoding, as text (setVolume).
    const sparse::Store* digestOf_ = nullptr;
    uint64_t storeDigest_ = 0;
    std::string volumeKey_;
};

}  // namespace svi::render
