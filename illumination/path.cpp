// path: Monte Carlo volumetric path tracing, the ground truth of the lit
// techniques (survey section 4.6). The shader (shaders/path_trace.comp) is a
// whole frame shader rather than a shade() in the ray-cast template: it
// tracks free paths by delta tracking, shadow rays by ratio tracking, with
// next-event estimation of directional and point lights and of a lat-long
// environment map, importance-sampled (or a uniform environment, which the
// paths that escape bring back).
//
// Its "cache" is what the tracking needs beside the pool: a majorant of
// sigma_t per level-0 brick, from the store's brick statistics and the
// transfer function (no voxel is read). It is rebuilt whenever the page
// table changes (a streaming pool's arrivals, a new level), so an ancestor
// standing in for a brick is bounded by its own statistics. With a map, the
// cache also holds the map's sampling tables, built once per map.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numbers>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/pipeline.h"
#include "illumination/spherical_harmonics.h"
#include "illumination/technique.h"
#include "shaders/shared/frame_params.h"
#include "sparse/errors.h"
#include "sparse/types.h"
#include "streaming/brick_assembler.h"
#include "streaming/brick_pool.h"
#include "streaming/memory_budget.h"

namespace svi::illumination {

void validate(const PathParams& p) {
    if (p.spp < 1 || p.spp > (1u << 20)) throw InputError("", "--spp", "must be a whole number from 1 to 1048576");
    if (p.bounces > 1024) throw InputError("", "--bounces", "must be a whole number from 0 to 1024");
    if (!(p.g > -0.99 && p.g < 0.99)) throw InputError("", "--phase-g", "must be in (-0.99, 0.99)");
}

namespace {

// Matches the PathBlock uniform of shaders/path_trace.comp.
struct PathBlock {
    gpu::uvec4 count;        // spp, bounces, seed, unused
    gpu::vec4 phase;         // g
    gpu::uvec4 environment;  // the map's width, height; 1 where it has light to sample
};

// The environment map as shaders/path_trace.comp samples it, in one float
// array: per texel (row-major, row 0 at the top) its radiance and the
// solid-angle density of the directions that sampling draws in it; then per
// row the cumulative distribution over its texels; then the cumulative
// distribution over rows. A texel's weight is its mean radiance times its
// exact solid angle (2π/W)(cos θ0 − cos θ1), and within a texel directions
// are uniform in φ and cos θ, so the density is constant there: the mean
// radiance over the sum of all weights. A uniform map is then sampled
// uniformly over the sphere.
std::vector<float> environmentTables(const sh::Environment& e, bool& hasLight) {
    const uint32_t W = e.width, H = e.height;
    std::vector<double> weight(size_t(W) * H), rowSum(H, 0.0);
    for (uint32_t j = 0; j < H; ++j) {
        const double omega = 2 * std::numbers::pi / W *
                             (std::cos(std::numbers::pi * j / H) - std::cos(std::numbers::pi * (j + 1) / H));
        for (uint32_t i = 0; i < W; ++i) {
            const glm::vec3 c = e.texels[size_t(j) * W + i];
            weight[size_t(j) * W + i] = (double(c.r) + c.g + c.b) / 3 * omega;
            rowSum[j] += weight[size_t(j) * W + i];
        }
    }
    double total = 0;
    for (double r : rowSum) total += r;
    hasLight = total > 0;
    std::vector<float> t(size_t(W) * H * 5 + H);
    float* texel = t.data();
    float* rowCdf = texel + size_t(W) * H * 4;
    float* cdf = rowCdf + size_t(W) * H;
    double rows = 0;
    for (uint32_t j = 0; j < H; ++j) {
        double acc = 0;
        for (uint32_t i = 0; i < W; ++i) {
            const size_t k = size_t(j) * W + i;
            const glm::vec3 c = e.texels[k];
            texel[4 * k] = c.r, texel[4 * k + 1] = c.g, texel[4 * k + 2] = c.b;
            texel[4 * k + 3] = hasLight ? float((double(c.r) + c.g + c.b) / 3 / total) : 0.0f;
            acc += weight[k];
            // A dark row is never drawn; uniform keeps its table well formed.
            rowCdf[k] = i + 1 == W ? 1.0f : float(rowSum[j] > 0 ? acc / rowSum[j] : double(i + 1) / W);
        }
        rows += rowSum[j];
        cdf[j] = j + 1 == H ? 1.0f : float(hasLight ? rows / total : double(j + 1) / H);
    }
    return t;
}

// alpha = 1 would make sigma_t infinite; the shader clamps the same way.
constexpr double kAlphaMax = 0.999999;

class PathCache final : public Cache {
public:
    double update(const VolumeOnDevice& v, const TechniqueParams& tp) override {
        validate(tp.path);
        const auto t0 = std::chrono::steady_clock::now();
        if (tp.environment != environment_ || !envTables_.size()) uploadEnvironment(v, tp.environment);
        const PathBlock block{{tp.path.spp, tp.path.bounces, tp.path.seed, 0},
                              {float(tp.path.g), 0, 0, 0},
                              {environment_ ? environment_->width : 0, environment_ ? environment_->height : 0,
                               envHasLight_ ? 1u : 0u, 0}};
        if (!params_.size()) {
            params_ = gpu::Buffer(*v.ctx, sizeof(PathBlock), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device);
        }
        params_.upload(std::as_bytes(std::span(&block, 1)));
        const auto& page = v.pool->pageTable();
        if (page == lastPage_ && majorants_.size()) return 0;
        fit(v, page.size());
        double sigmaSum = 0, majorantSum = 0;
        std::vector<float> m(page.size(), 0.0f);
        const auto& dims = v.pool->pageDims();
        const double deltaRef = v.volume->march.w;
        for (uint32_t z = 0; z < dims[2]; ++z)
            for (uint32_t y = 0; y < dims[1]; ++y)
                for (uint32_t x = 0; x < dims[0]; ++x) {
                    const size_t i = v.pool->pageIndex(x, y, z);
                    if (!usable(page[i])) continue;
                    auto range = rangeOf(v, i);
                    // Where the entry blends towards +side neighbours of
                    // another level, a sample mixes their values too.
                    if (page[i] & gpu::kPageBlendBit)
                        for (uint32_t c = 1; c < 8; ++c) {
                            const uint32_t nx = x + (c & 1), ny = y + ((c >> 1) & 1), nz = z + (c >> 2);
                            if (nx >= dims[0] || ny >= dims[1] || nz >= dims[2]) continue;
                            const size_t j = v.pool->pageIndex(nx, ny, nz);
                            if (!usable(page[j])) continue;
                            const auto r = rangeOf(v, j);
                            range = {std::min(range[0], r[0]), std::max(range[1], r[1])};
                        }
                    const double alpha = std::min(v.maxOpacity(range[0], range[1]), kAlphaMax);
                    // A little above the bound: float rounding in the shader must not exceed it.
                    m[i] = float(-std::log1p(-alpha) / deltaRef * 1.001);
                    if (m[i] > 0) sigmaSum += meanSigma(v, i, deltaRef), majorantSum += m[i];
                }
        majorants_.upload(std::as_bytes(std::span(m)));
        lastPage_ = page;
        bricks_ = uint64_t(std::count_if(m.begin(), m.end(), [](float x) { return x > 0; }));
        tightness_ = majorantSum > 0 ? sigmaSum / majorantSum : 0;
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }

    void bind(gpu::ComputePipeline& pipe) const override {
        pipe.bind(9, majorants_);
        pipe.bind(10, params_);
        pipe.bind(11, envTables_);
    }
    uint64_t bytes() const override { return majorants_.size() + params_.size() + envTables_.size(); }
    uint64_t bricks() const override { return bricks_; }  // level-0 bricks with a majorant
    // How tight the majorants are: the fraction of delta tracking's
    // tentative collisions that are real, for rays that cross every brick
    // alike (each brick's mean sigma_t, from its histogram, over its
    // majorant). 1: no null collisions; the cost of tracking goes as its
    // inverse.
    std::vector<std::pair<std::string, double>> figures() const override {
        return {{"majorant_tightness", tightness_}, {"bricks_with_a_majorant", double(bricks_)}};
    }

private:
    static bool usable(uint32_t e) { return (e & gpu::kPageVisibleBit) && (e & gpu::kPageSlotMask); }

    // The mean sigma_t over the voxels of page entry i's resident brick,
    // from its histogram's bin centres.
    static double meanSigma(const VolumeOnDevice& v, size_t i, double deltaRef) {
        const auto key = v.pool->residentKey(i);
        const auto stats = key ? v.store->stats(*key) : std::nullopt;
        if (!stats) return 0;
        double n = 0, sum = 0;
        for (int b = 0; b < sparse::kHistogramBins; ++b) {
            const double c = stats->histogram[size_t(b)];
            if (c == 0) continue;
            const double value = stats->min + (stats->max - stats->min) * (b + 0.5) / sparse::kHistogramBins;
            sum += c * -std::log1p(-std::min(v.opacity(value), kAlphaMax)) / deltaRef;
            n += c;
        }
        return n > 0 ? sum / n : 0;
    }

    // Values a sample in page entry i can read: the resident brick's and its
    // apron's (the 26 neighbours of its level).
    static std::array<double, 2> rangeOf(const VolumeOnDevice& v, size_t i) {
        const auto key = v.pool->residentKey(i);
        if (!key) return {0, 0};
        return streaming::neighbourhoodRange(*v.store, *key);
    }

    void fit(const VolumeOnDevice& v, size_t entries) {
        const uint64_t bytes = entries * sizeof(float);
        if (majorants_.size() == bytes) return;
        majorants_ = gpu::Buffer();
        reservation_.reset();
        reservation_ = v.memory->reserve(bytes + sizeof(PathBlock), "path majorants");
        if (!reservation_)
            throw streaming::BudgetError("the path majorants need " + sparse::formatBytes(bytes) + ", the budget has " +
                                         sparse::formatBytes(v.memory->available()) + " left");
        majorants_ = gpu::Buffer(*v.ctx, bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, gpu::MemoryUse::Device);
    }

    // The map's sampling tables (environmentTables), in the ledger; without
    // a map one texel's worth, since binding 11 must hold a buffer.
    void uploadEnvironment(const VolumeOnDevice& v, const std::shared_ptr<const sh::Environment>& e) {
        std::vector<float> t(6, 0.0f);
        envHasLight_ = false;
        if (e) t = environmentTables(*e, envHasLight_);
        const uint64_t bytes = t.size() * sizeof(float);
        envTables_ = gpu::Buffer();
        envReservation_.reset();
        envReservation_ = v.memory->reserve(bytes, "path environment tables");
        if (!envReservation_)
            throw streaming::BudgetError("the path environment tables need " + sparse::formatBytes(bytes) +
                                         ", the budget has " + sparse::formatBytes(v.memory->available()) + " left");
        envTables_ = gpu::Buffer(*v.ctx, bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, gpu::MemoryUse::Device);
        envTables_.upload(std::as_bytes(std::span(t)));
        environment_ = e;
    }

    gpu::Buffer majorants_, params_, envTables_;
    std::optional<streaming::Reservation> reservation_, envReservation_;
    std::shared_ptr<const sh::Environment> environment_;  // the map envTables_ holds
    bool envHasLight_ = false;
    std::vector<uint32_t> lastPage_;
    uint64_t bricks_ = 0;
    double tightness_ = 0;
};

class PathTracing final : public Technique {
public:
    std::string_view name() const override { return "path"; }
    std::string_view description() const override {
        return "Monte Carlo path tracing (delta and ratio tracking, multiple scattering): the ground truth";
    }
    std::string shaderName() const override { return "path_trace"; }
    bool usesLights() const override { return true; }
    std::vector<gpu::BindingSpec> extraBindings() const override {
        return {{9, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                {10, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER},
                {11, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER}};
    }
    // Constant 1: whether the environment is a map (next-event estimation
    // of it, with multiple importance sampling against the phase) or the
    // uniform ka La (escaping paths bring it back, exactly in a furnace).
    std::vector<uint32_t> specialization(const TechniqueParams& tp) const override {
        return {tp.environment ? 1u : 0u};
    }
    std::unique_ptr<Cache> makeCache() const override { return std::make_unique<PathCache>(); }
    // A sample on the phantom loops about 500 times (free flights, shadow
    // rays, brick walks): lavapipe cut single dispatches of more than about
    // 130 samples per pixel short, darkening the image by 16 % at 256 spp
    // and 57 % at 1024 (measured). Eight samples per pass leave the limit
    // room for paths 16 times longer.
    uint32_t framePasses(const TechniqueParams& p) const override { return (p.path.spp + kSamplesPerPass - 1) / kSamplesPerPass; }
    static constexpr uint32_t kSamplesPerPass = 8;
    // The same light as pwi, so the two compare under one light by default.
    std::vector<Light> defaultLights(const glm::dvec3& view) const override {
        return pwiTechnique().defaultLights(view);
    }
};

}  // namespace

const Technique& pathTechnique() {
    static const PathTracing t;
    return t;
}

}  // namespace svi::illumination
