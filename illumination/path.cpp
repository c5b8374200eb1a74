// path: Monte Carlo volumetric path tracing, the ground truth of the lit
// techniques (survey section 4.6). The shader (shaders/path_trace.comp) is a
// whole frame shader rather than a shade() in the ray-cast template: it
// tracks free paths by delta tracking, shadow rays by ratio tracking, with
// next-event estimation of directional and point lights and of a lat-long
// environment map, importance-sampled (or a uniform environment, which the
// paths that escape bring back).
//
// Its "cache" is what the tracking needs beside the pool: a majorant of
// sigma_t per cell of a grid K times finer than the bricks (K = 4 where the
// budget allows), from the value range of the voxels a sample in the cell
// can read (the resident bricks' voxels, read once per brick while it is
// resident) and the transfer function. Per brick, from the store's brick
// statistics, the bound was 20 to 70 times the mean sigma_t: a brick holds
// a cloud's core and its empty fringe, a skull and air. It is rebuilt
// whenever the page table changes (a streaming pool's arrivals, a new
// level), so an ancestor standing in for a brick is bounded by its own
// voxels. Entries that blend across levels keep one bound per brick from
// the statistics of every brick they mix. With a map, the cache also holds
// the map's sampling tables, built once per map.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numbers>
#include <unordered_map>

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
}

void validatePhaseG(double g) {
    if (!(g > -0.99 && g < 0.99)) throw InputError("", "--phase-g", "must be in (-0.99, 0.99)");
}

namespace {

// Matches the PathBlock uniform of shaders/path_trace.comp.
struct PathBlock {
    gpu::uvec4 count;        // spp, bounces, seed, majorant cells per brick edge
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
        passes_.clear();
        validate(tp.path);
        validatePhaseG(tp.phaseG);
        const auto t0 = std::chrono::steady_clock::now();
        if (tp.environment != environment_ || !envTables_.size()) uploadEnvironment(v, tp.environment);
        if (!cellsPerBrick_) cellsPerBrick_ = chooseCells(v);
        const PathBlock block{{tp.path.spp, tp.path.bounces, tp.path.seed, cellsPerBrick_},
                              {float(tp.phaseG), 0, 0, 0},
                              {environment_ ? environment_->width : 0, environment_ ? environment_->height : 0,
                               envHasLight_ ? 1u : 0u, 0}};
        if (!params_.size()) {
            params_ = gpu::Buffer(*v.ctx, sizeof(PathBlock), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device,
                                  "path majorants");
        }
        params_.upload(std::as_bytes(std::span(&block, 1)));
        const auto& page = v.pool->pageTable();
        if (page == lastPage_ && majorants_.size()) return 0;
        const auto& pd = v.pool->pageDims();
        const auto& info = v.store->info();
        const uint32_t B = info.brickSize, K = cellsPerBrick_, C = B / K;
        const auto cd = cellGrid(info, C);  // cells of C level-0 voxels over the volume
        const size_t cells = size_t(cd[0]) * cd[1] * cd[2];
        fit(v, cells, blockBytes(v, K));
        blocksOfResident(v, page, K);
        double sigmaSum = 0, majorantSum = 0;
        std::vector<float> m(cells, 0.0f);
        const double deltaRef = v.volume->march.w;
        auto majorantOf = [&](std::array<double, 2> range) {
            const double alpha = std::min(v.maxOpacity(range[0], range[1]), kAlphaMax);
            // A little above the bound: float rounding in the shader must not exceed it.
            return float(-std::log1p(-alpha) / deltaRef * 1.001);
        };
        bricks_ = 0;
        for (uint32_t z = 0; z < pd[2]; ++z)
            for (uint32_t y = 0; y < pd[1]; ++y)
                for (uint32_t x = 0; x < pd[0]; ++x) {
                    const size_t i = v.pool->pageIndex(x, y, z);
                    if (!usable(page[i])) continue;
                    const auto key = v.pool->residentKey(i);
                    if (!key) continue;
                    // Where the entry blends towards +side neighbours of
                    // another level, a sample mixes their values too: one
                    // bound for the brick from the statistics of all of them.
                    const bool blends = page[i] & gpu::kPageBlendBit;
                    float brickMajorant = 0;
                    if (blends) {
                        auto range = streaming::neighbourhoodRange(*v.store, *key);
                        for (uint32_t c = 1; c < 8; ++c) {
                            const uint32_t nx = x + (c & 1), ny = y + ((c >> 1) & 1), nz = z + (c >> 2);
                            if (nx >= pd[0] || ny >= pd[1] || nz >= pd[2]) continue;
                            const size_t j = v.pool->pageIndex(nx, ny, nz);
                            const auto other = usable(page[j]) ? v.pool->residentKey(j) : std::nullopt;
                            if (!other) continue;
                            const auto r = streaming::neighbourhoodRange(*v.store, *other);
                            range = {std::min(range[0], r[0]), std::max(range[1], r[1])};
                        }
                        brickMajorant = majorantOf(range);
                    }
                    const double mean = meanSigma(v, *key, deltaRef);
                    bool any = false;
                    for (uint32_t w = 0; w < K; ++w)
                        for (uint32_t u = 0; u < K; ++u)
                            for (uint32_t t = 0; t < K; ++t) {
                                const uint32_t cx = x * K + t, cy = y * K + u, cz = z * K + w;
                                if (cx >= cd[0] || cy >= cd[1] || cz >= cd[2]) continue;
                                const float mc = blends ? brickMajorant : majorantOf(cellRange(v, *key, {cx, cy, cz}, C));
                                m[cx + size_t(cd[0]) * (cy + size_t(cd[1]) * cz)] = mc;
                                // The brick's mean over each of its cells: the
                                // cells' means average to it (an empty cell's is 0).
                                sigmaSum += mean, majorantSum += mc, any |= mc > 0;
                            }
                    bricks_ += any;
                }
        majorants_.upload(std::as_bytes(std::span(m)));
        lastPage_ = page;
        cells_ = uint64_t(std::count_if(m.begin(), m.end(), [](float x) { return x > 0; }));
        tightness_ = majorantSum > 0 ? sigmaSum / majorantSum : 0;
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        passes_ = {{"majorants", seconds}};  // on the host: one bound per cell of resident bricks
        return seconds;
    }

    void bind(gpu::ComputePipeline& pipe) const override {
        pipe.bind(9, majorants_);
        pipe.bind(10, params_);
        pipe.bind(11, envTables_);
    }
    uint64_t bytes() const override { return majorants_.size() + params_.size() + envTables_.size(); }
    uint64_t bricks() const override { return bricks_; }  // level-0 bricks with a majorant
    // How tight the majorants are: the fraction of delta tracking's
    // tentative collisions that are real, for rays that cross every cell
    // alike (each cell's brick's mean sigma_t, from the brick's histogram,
    // over the cell's majorant). 1: no null collisions; the cost of
    // tracking goes as its inverse.
    std::vector<std::pair<std::string, double>> figures() const override {
        return {{"majorant_tightness", tightness_},
                {"bricks_with_a_majorant", double(bricks_)},
                {"cells_with_a_majorant", double(cells_)}};
    }

private:
    static bool usable(uint32_t e) { return (e & gpu::kPageVisibleBit) && (e & gpu::kPageSlotMask); }

    // The mean sigma_t over the voxels of a brick, from its histogram's bin centres.
    static double meanSigma(const VolumeOnDevice& v, const sparse::BrickKey& key, double deltaRef) {
        const auto stats = v.store->stats(key);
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

    // The cell grid over the volume for cells of C level-0 voxels.
    static std::array<uint32_t, 3> cellGrid(const sparse::StoreInfo& info, uint32_t C) {
        std::array<uint32_t, 3> cd;
        for (int a = 0; a < 3; ++a) cd[a] = uint32_t((info.dims[a] + C - 1) / C);
        return cd;
    }
    // The block ranges' bytes at most: K^3 blocks for each slot of the pool.
    static uint64_t blockBytes(const VolumeOnDevice& v, uint32_t K) {
        return uint64_t(v.pool->layout().capacity) * K * K * K * sizeof(std::array<float, 2>);
    }
    // Majorant cells per brick edge: 4 (cells of B/4 voxels, at least 2),
    // the walk's cost per cell against the null collisions a finer bound
    // saves; 2 or 1 where the cells and block ranges would take more than
    // an eighth of the budget left (a small budget keeps its bricks).
    static uint32_t chooseCells(const VolumeOnDevice& v) {
        const auto& info = v.store->info();
        for (uint32_t K = std::min(4u, info.brickSize / 2); K > 1; K /= 2) {
            const auto cd = cellGrid(info, info.brickSize / K);
            const uint64_t need = uint64_t(cd[0]) * cd[1] * cd[2] * sizeof(float) + blockBytes(v, K);
            if (need <= v.memory->available() / 8) return K;
        }
        return 1;
    }

    // Per resident brick, the [min, max] of its voxels inside the volume over
    // each block of C x C x C of its own level's voxels (x fastest), read
    // from the store once while the brick stays resident.
    void blocksOfResident(const VolumeOnDevice& v, const std::vector<uint32_t>& page, uint32_t K) {
        const auto& info = v.store->info();
        const uint32_t B = info.brickSize, C = B / K;
        std::unordered_map<uint64_t, std::vector<std::array<float, 2>>> kept;
        std::vector<std::byte> bytes;
        std::vector<float> voxels;
        for (size_t i = 0; i < page.size(); ++i) {
            if (!usable(page[i])) continue;
            const auto key = v.pool->residentKey(i);
            if (!key || kept.count(streaming::brickKeyHash(*key))) continue;
            if (auto it = blocks_.find(streaming::brickKeyHash(*key)); it != blocks_.end()) {
                kept.emplace(it->first, std::move(it->second));
                continue;
            }
            bytes.resize(info.brickBytes());
            voxels.resize(size_t(B) * B * B);
            v.store->read(*key, bytes);
            streaming::decodeVoxels(info.type, bytes, voxels);
            const auto& ld = info.levels[key->level].dims;
            std::vector<std::array<float, 2>> r(size_t(K) * K * K, {3e38f, -3e38f});
            for (uint32_t z = 0; z < B && uint64_t(key->z) * B + z < ld[2]; ++z)
                for (uint32_t y = 0; y < B && uint64_t(key->y) * B + y < ld[1]; ++y)
                    for (uint32_t x = 0; x < B && uint64_t(key->x) * B + x < ld[0]; ++x) {
                        const float f = voxels[(size_t(z) * B + y) * B + x];
                        auto& b = r[(size_t(z / C) * K + y / C) * K + x / C];
                        b = {std::min(b[0], f), std::max(b[1], f)};
                    }
            kept.emplace(streaming::brickKeyHash(*key), std::move(r));
        }
        blocks_ = std::move(kept);  // bricks no longer resident are dropped
    }

    // The values a sample in level-0 cell `cell` (cells of C voxels) can
    // read from the resident brick `key` of level m: the level-m voxels
    // trilinear interpolation reaches there (one beyond the cell's last),
    // bounded by the blocks holding them, across brick faces too (the
    // neighbour brick's blocks where it is resident, else its statistics,
    // else the background).
    std::array<double, 2> cellRange(const VolumeOnDevice& v, const sparse::BrickKey& key, std::array<uint32_t, 3> cell,
                                    uint32_t C) const {
        const auto& info = v.store->info();
        const int64_t B = info.brickSize, K = B / C;
        const double scale = std::ldexp(1.0, -int(key.level));
        const auto& lb = info.levels[key.level].bricks;
        int64_t lo[3], hi[3];  // the level's blocks, in blocks from the level's origin
        for (int a = 0; a < 3; ++a) {
            const double p0 = std::max(0.0, double(cell[a]) * C), p1 = double(cell[a] + 1) * C;
            const double q0 = (p0 + 0.5) * scale - 0.5, q1 = (p1 + 0.5) * scale - 0.5;
            // Samples read floor(q) and floor(q) + 1 for q in [q0, q1).
            lo[a] = int64_t(std::floor(std::max(q0, 0.0) / C));
            hi[a] = int64_t(std::floor((std::floor(std::max(q1, 0.0)) + 1) / C));
        }
        double rlo = 1e300, rhi = -1e300;
        for (int64_t bz = lo[2]; bz <= hi[2]; ++bz)
            for (int64_t by = lo[1]; by <= hi[1]; ++by)
                for (int64_t bx = lo[0]; bx <= hi[0]; ++bx) {
                    const int64_t b[3] = {bx, by, bz};
                    int64_t brick[3], local[3];
                    bool inside = true;
                    for (int a = 0; a < 3; ++a) {
                        if (b[a] < 0) { inside = false; break; }  // beyond the border: clamped to the edge
                        brick[a] = b[a] / K;
                        local[a] = b[a] % K;
                        if (brick[a] >= int64_t(lb[a])) inside = false;
                    }
                    if (!inside) continue;
                    const sparse::BrickKey k{key.level, uint32_t(brick[0]), uint32_t(brick[1]), uint32_t(brick[2])};
                    std::array<double, 2> r;
                    if (auto it = blocks_.find(streaming::brickKeyHash(k)); it != blocks_.end()) {
                        const auto& f = it->second[size_t((local[2] * K + local[1]) * K + local[0])];
                        if (f[0] > f[1]) continue;  // a block wholly outside the volume
                        r = {f[0], f[1]};
                    } else if (const auto st = v.store->stats(k)) {
                        r = {st->min, st->max};
                    } else {
                        r = {info.background, info.background};
                    }
                    rlo = std::min(rlo, r[0]);
                    rhi = std::max(rhi, r[1]);
                }
        return rlo <= rhi ? std::array<double, 2>{rlo, rhi} : std::array<double, 2>{info.background, info.background};
    }

    // The majorant buffer (`cells` floats) and, on the host, the block
    // ranges (`hostBytes` at most), in the ledger.
    void fit(const VolumeOnDevice& v, size_t cells, uint64_t hostBytes) {
        const uint64_t bytes = cells * sizeof(float);
        if (majorants_.size() == bytes) return;
        majorants_ = gpu::Buffer();
        reservation_.reset();
        reservation_ = v.memory->reserve(bytes + hostBytes + sizeof(PathBlock), "path majorants");
        if (!reservation_)
            throw streaming::BudgetError("the path majorants need " + sparse::formatBytes(bytes + hostBytes) +
                                         ", the budget has " + sparse::formatBytes(v.memory->available()) + " left");
        majorants_ = gpu::Buffer(*v.ctx, bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, gpu::MemoryUse::Device, "path majorants");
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
        envTables_ = gpu::Buffer(*v.ctx, bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, gpu::MemoryUse::Device,
                                 "path environment tables");
        envTables_.upload(std::as_bytes(std::span(t)));
        environment_ = e;
    }

    gpu::Buffer majorants_, params_, envTables_;
    std::optional<streaming::Reservation> reservation_, envReservation_;
    std::shared_ptr<const sh::Environment> environment_;  // the map envTables_ holds
    bool envHasLight_ = false;
    std::vector<uint32_t> lastPage_;
    std::unordered_map<uint64_t, std::vector<std::array<float, 2>>> blocks_;  // blocksOfResident, by streaming::brickKeyHash
    uint32_t cellsPerBrick_ = 0;  // chooseCells, once per volume
    uint64_t bricks_ = 0, cells_ = 0;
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
    bool takesAreaLights() const override { return true; }
    // ka La, the ambient light of pwi, lao and phong: path is their ground truth.
    std::string_view defaultEnvironment() const override { return "uniform"; }
    std::vector<gpu::BindingSpec> extraBindings() const override {
        return {{9, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER},
                {10, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER},
                {11, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER}};
    }
    // Constant 1: whether the environment is a map (next-event estimation
    // of it, with multiple importance sampling against the phase) or the
    // uniform ka La (escaping paths bring it back, exactly in a furnace).
    std::vector<uint32_t> specialization(const TechniqueParams& tp, size_t) const override {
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
