#include "render/renderer.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <cmath>
#include <limits>
#include <glm/glm.hpp>
#include <glm/mat3x3.hpp>

#include "gpu/pipeline.h"
#include "illumination/cache_file.h"
#include "shaders/shared/frame_params.h"
#include "sparse/errors.h"

namespace svi::render {

namespace {
gpu::vec4 v4(const glm::dvec3& v, float w = 0) { return {float(v.x), float(v.y), float(v.z), w}; }
float bitsAsFloat(uint32_t u) { float f; std::memcpy(&f, &u, 4); return f; }

/// Makes a dispatch's buffer writes visible to the host's reads after the wait.
void shaderWritesToHost(VkCommandBuffer cmd) {
    VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0,
                         nullptr);
}
}  // namespace

VolumeGeometry geometryOf(const sparse::StoreInfo& info) {
    VolumeGeometry g;
    g.origin = glm::dvec3(info.origin[0], info.origin[1], info.origin[2]);
    for (int a = 0; a < 3; ++a)
        g.indexToWorld[a] = glm::dvec3(info.axes[a][0], info.axes[a][1], info.axes[a][2]) * info.spacing[a];
    g.worldToIndex = glm::inverse(g.indexToWorld);
    g.gradientToWorld = glm::transpose(g.worldToIndex);
    g.indexMin = glm::dvec3(-0.5);
    g.indexMax = glm::dvec3(double(info.dims[0]), double(info.dims[1]), double(info.dims[2])) - 0.5;
    // The bounding box of the parallelepiped: the extremes of its 8 corners.
    g.boxMin = glm::dvec3(std::numeric_limits<double>::max());
    g.boxMax = -g.boxMin;
    for (int c = 0; c < 8; ++c) {
        const glm::dvec3 idx((c & 1) ? g.indexMax.x : g.indexMin.x, (c & 2) ? g.indexMax.y : g.indexMin.y,
                             (c & 4) ? g.indexMax.z : g.indexMin.z);
        const glm::dvec3 w = g.toWorld(idx);
        g.boxMin = glm::min(g.boxMin, w);
        g.boxMax = glm::max(g.boxMax, w);
    }
    g.deltaRef = std::min({info.spacing[0], info.spacing[1], info.spacing[2]});
    return g;
}

std::vector<illumination::Light> effectiveLights(const FrameSettings& s) {
    if (!s.lights.empty() || !s.technique->usesLights()) return s.lights;
    return s.technique->defaultLights(glm::normalize(s.camera.target - s.camera.eye));
}

streaming::LodView lodViewOf(const FrameSettings& s) {
    streaming::LodView lv;
    lv.eye = {s.camera.eye.x, s.camera.eye.y, s.camera.eye.z};
    lv.orthographic = s.camera.projection == Projection::Orthographic;
    lv.pixelsPerRadian = double(s.height) / (s.camera.vfovDegrees * M_PI / 180.0);
    lv.pixelsPerWorld = double(s.height) / s.camera.orthoHeight;
    lv.imagePixels = double(s.width) * s.height;
    const glm::dvec3 fwd = glm::normalize(s.camera.target - s.camera.eye);
    lv.forward = {fwd.x, fwd.y, fwd.z};
    if (!lv.orthographic) {
        const double halfH = std::tan(s.camera.vfovDegrees * M_PI / 360.0);
        const double aspect = double(s.width) / double(s.height);
        lv.halfDiagonalRadians = std::atan(halfH * std::sqrt(1.0 + aspect * aspect));
    }
    return lv;
}

uint64_t frameReserveBytes(uint32_t width, uint32_t height) {
    return (uint64_t(width) * height + 1) * 44 + gpu::kPassParameterBytes;
}

Renderer::Renderer(gpu::Context& ctx) : ctx_(ctx) {}
Renderer::~Renderer() = default;

namespace {

// What the pool needs of the transfer function, holding a copy of it.
streaming::PoolTransfer poolTransfer(const TransferFunction& tf) {
    streaming::PoolTransfer t;
    t.colour = [tf](double v) {
        const auto c = tf.evaluate(v);
        return std::array<double, 4>{c.r, c.g, c.b, c.a};
    };
    t.maxOpacity = [tf](double lo, double hi) { return tf.maxOpacity(lo, hi); };
    t.lo = tf.points().front().value;
    t.hi = tf.points().back().value;
    return t;
}

}  // namespace

void Renderer::setVolume(const sparse::Store& store, const TransferFunction& tf, const streaming::PoolOptions& options) {
    // What the previous pool's ledger holds goes before the pool (and the
    // ledger it may own).
    caches_.clear();
    frame_.reset();
    tfTable_ = gpu::Image();
    tfTableBytes_ = {};
    pool_.reset();
    selectedView_.clear();
    // The options without a cut; the cut (resident) apart.
    poolOptions_ = options;
    poolOptions_.lodTolerance = 0;
    poolOptions_.lodView.reset();
    cutTolerance_ = options.residentCut() ? options.lodTolerance : 0;
    cutView_ = options.residentCut() ? options.lodView : std::nullopt;
    store_ = &store;
    digestOf_ = nullptr;
    tf_ = tf;
    pool_ = std::make_unique<streaming::DevicePool>(ctx_, store, poolTransfer(tf), options);

    // The table spans the control points: outside them the function is
    // constant, and the clamp-to-edge sampler gives the end entries there.
    const auto& pts = tf.points();
    tfLo_ = pts.front().value;
    tfHi_ = pts.back().value;
    // The shaders work in data values divided by a power of two (exact in
    // floats) that brings the largest magnitude of the data and the table's
    // range to at most 1: float voxels spanning +-3e38 have a range wider
    // than a float holds, and a table scale of 1/range below the smallest
    // normal float (flushed to 0 on GPUs), which broke the image.
    const auto& enc = pool_->encoding();
    const double largest = std::max({std::abs(enc.offset), std::abs(enc.offset + enc.scale * enc.maxCode()),
                                     std::abs(tfLo_), std::abs(tfHi_)});
    valueUnit_ = largest > 0 && std::isfinite(largest) ? std::exp2(std::ceil(std::log2(largest))) : 1.0;
    std::vector<float> texels(size_t(gpu::kTfTableSize) * 4);
    for (uint32_t i = 0; i < gpu::kTfTableSize; ++i) {
        const double v = tfLo_ + (tfHi_ - tfLo_) * i / double(gpu::kTfTableSize - 1);
        const glm::dvec4 c = tf.evaluate(v);
        for (int k = 0; k < 4; ++k) texels[i * 4 + k] = float(c[k]);
    }
    auto r = pool_->memory().reserve(texels.size() * sizeof(float), "transfer-function table");
    if (!r)
        throw streaming::BudgetError("the transfer-function table needs " + sparse::formatBytes(texels.size() * 4) +
                                     ", the memory budget has " + sparse::formatBytes(pool_->memory().available()) + " left");
    tfTableBytes_ = std::move(*r);
    // What every cache's values depend on besides the store and the
    // technique: the table the passes sample, its range, and the atlas's codes.
    uint64_t h = illumination::digestAppend(illumination::kDigestStart, texels.data(), texels.size() * sizeof(float));
    for (double d : {tfLo_, tfHi_, valueUnit_}) h = illumination::digestAppend(h, &d, sizeof d);
    char key[160];
    std::snprintf(key, sizeof key, "tf %016llx, atlas %u-bit offset %.17g scale %.17g", (unsigned long long)h,
                  enc.bytesPerVoxel() * 8, enc.offset, enc.scale);
    volumeKey_ = key;
    tfTable_ = gpu::Image(ctx_, VK_IMAGE_TYPE_1D, VK_FORMAT_R32G32B32A32_SFLOAT, {gpu::kTfTableSize, 1, 1},
                          "transfer-function table");
    tfTable_.uploadAll(std::as_bytes(std::span(texels)));
}

FrameResult Renderer::render(const FrameSettings& s) {
    if (!pool_) throw std::logic_error("Renderer::render before setVolume");
    s.camera.validate();
    if (s.width == 0 || s.height == 0) throw InputError("", "--size", "image size must be positive");
    const uint64_t pixels = uint64_t(s.width) * s.height;
    // The output binding holds one band of rows: a frame larger than the
    // device binds renders band by band (lavapipe binds 128 MiB: 2896^2 at once).
    const uint64_t maxRange = ctx_.properties().limits.maxStorageBufferRange;
    uint32_t tileRows = uint32_t(std::clamp<uint64_t>(maxRange / (uint64_t(s.width) * 16), 1, s.height));
    if (s.maxTileRows) tileRows = std::min(tileRows, s.maxTileRows);
    const uint64_t tilePixels = uint64_t(s.width) * tileRows;
    if (!(s.stepVoxels > 0 && std::isfinite(s.stepVoxels))) throw InputError("", "--step", "must be positive");

    const sparse::StoreInfo& info = store_->info();
    const VolumeGeometry geo = geometryOf(info);
    if (!(s.lodTolerance >= 0 && s.lodTolerance <= 1)) throw InputError("", "--lod-tolerance", "must be in [0, 1]");
    // A new view selects new levels (screen footprints changed); resident,
    // a new cut (tolerance or view) loads the pool anew.
    const streaming::LodView lv = lodViewOf(s);
    if (pool_->streaming()) {
        const std::string view = s.camera.describe() + " " + std::to_string(s.width) + "x" + std::to_string(s.height) +
                                 " " + std::to_string(s.lodTolerance);
        if (view != selectedView_) {
            pool_->select(lv, s.lodTolerance);
            selectedView_ = view;
        }
    } else if (s.lodTolerance != cutTolerance_ || (s.lodTolerance > 0 && !(cutView_ && *cutView_ == lv))) {
        streaming::PoolOptions po = poolOptions_;
        po.lodTolerance = s.lodTolerance;
        po.lodView = lv;
        setVolume(*store_, TransferFunction(tf_), po);
    }
    const CameraBasis cb = basis(s.camera, s.width, s.height);
    const auto lights = effectiveLights(s);
    illumination::checkLights(*s.technique, lights);

    gpu::FrameParams fp{};
    fp.eye = v4(cb.eye);
    fp.forward = v4(cb.forward, bitsAsFloat(s.camera.projection == Projection::Orthographic ? gpu::kProjectionOrthographic
                                                                                              : gpu::kProjectionPerspective));
    fp.right = v4(cb.right);
    fp.up = v4(cb.up);
    // Rows of A^-1 (world -> level-0 index, w: the translation) and of
    // A^-T (index-space gradient -> world): the shader takes each ray into
    // index space once and maps each phong gradient back.
    const glm::dvec3 shift = -(geo.worldToIndex * geo.origin);
    for (int r = 0; r < 3; ++r) {
        fp.worldToIndex[r] = v4(glm::dvec3(geo.worldToIndex[0][r], geo.worldToIndex[1][r], geo.worldToIndex[2][r]),
                                float(shift[r]));
        fp.gradientToWorld[r] =
            v4(glm::dvec3(geo.gradientToWorld[0][r], geo.gradientToWorld[1][r], geo.gradientToWorld[2][r]));
        fp.indexToWorld[r] = v4(glm::dvec3(geo.indexToWorld[0][r], geo.indexToWorld[1][r], geo.indexToWorld[2][r]),
                                float(geo.origin[r]));
    }
    fp.background = v4(s.background, 1);
    fp.march = {float(s.stepVoxels * geo.deltaRef), float(s.terminateBelow), float(1u << pool_->level()),
                float(geo.deltaRef)};
    fp.material = {float(s.material.ka), float(s.material.kd), float(s.material.ks), float(s.material.shininess)};
    fp.ambient = v4(s.ambient);
    fp.medium = {float(s.params.phaseG), float(s.params.pwi.scatter), 0, 0};
    fp.image = {s.width, s.height, uint32_t(tf_.points().size()), uint32_t(lights.size())};
    // Lavapipe ends an invocation's loops after 65535 iterations in all:
    // a ray pauses after 3500 of its own (shaders/raycast.glsl,
    // RayStateBlock, says why that is safe), and the band is dispatched
    // again until none paused.
    fp.loops = {ctx_.loopLimit() ? 3500u : 0xFFFFFFFFu, 0, 0, 0};
    volumeParams(fp);

    std::vector<gpu::Light> lp;
    for (const auto& l : lights)
        lp.push_back({v4(l.vector, l.kind == illumination::Light::Kind::Point ? 1.0f : 0.0f), v4(l.color, float(l.spread))});
    if (lp.empty()) lp.push_back({});  // a binding must not be empty

    FrameBuffers& fb = frameBuffers(tilePixels, lp.size());
    fb.params.upload(std::as_bytes(std::span(&fp, 1)));
    fb.lights.upload(std::as_bytes(std::span(lp)));
    // FrameResult copies rgba and samples: 20 bytes per pixel of the frame
    // on the host, accounted while the frame renders.
    const uint64_t hostBytes = pixels * 20;
    auto hostRes = pool_->memory().reserve(hostBytes, "frame buffers");
    if (!hostRes)
        throw streaming::BudgetError("a " + std::to_string(s.width) + "x" + std::to_string(s.height) +
                                     " frame's image needs " + sparse::formatBytes(hostBytes) +
                                     ", the memory budget has " + sparse::formatBytes(pool_->memory().available()) +
                                     " left");
    gpu::Buffer &params = fb.params, &out = fb.out, &samples = fb.samples;

    // A resident pool with one level everywhere has no blend bits: the blend
    // code is compiled out. A streaming pool keeps one variant (its levels
    // change every frame; a second JIT compile would cost more). A resident
    // pool that maps a slot of another level anywhere (a stand-in without
    // seams) takes the blend variant too: phong's gradient stencil relies on
    // the pool's level everywhere without it.
    const bool blend = pool_->streaming() || pool_->pool().blendEntries() > 0 ||
                       pool_->pool().mapsOtherLevels(pool_->level());
    gpu::ComputePipeline* pipe = &pipeline(s.technique->shaderName(), {1, 3, 4, 5, 6, 7, 26}, blend, s.technique->extraBindings(),
                                           s.technique->specialization(s.params, lights.size()));
    pipe->bind(0, params);
    pipe->bind(1, pool_->pageTable());
    pipe->bind(2, tfTable_);
    pipe->bind(3, fb.lights);
    pipe->bind(4, out);
    pipe->bind(5, samples);
    pipe->bind(6, pool_->requests());
    pipe->bind(7, pool_->occupancy());
    pipe->bind(8, pool_->atlas());
    pipe->bind(26, fb.rayState);
    // A technique with a cache brings it up to date with the pool first.
    double updateSeconds = 0;
    illumination::Cache* cache = nullptr;
    if (auto& c = caches_[s.technique]; c || (c = s.technique->makeCache())) {
        cache = c.get();
        illumination::VolumeOnDevice vod;
        vod.ctx = &ctx_;
        vod.pipelines = &pipelines_;
        vod.atlas = &pool_->atlas();
        vod.tfTable = &tfTable_;
        vod.pageTable = &pool_->pageTable();
        vod.requests = &pool_->requests();
        vod.occupancy = &pool_->occupancy();
        vod.volume = &fp;
        vod.pool = &pool_->pool();
        vod.streaming = pool_->streaming();
        vod.memory = &pool_->deviceMemory();
        vod.hostMemory = &pool_->memory();
        vod.valueUnit = valueUnit_;
        vod.hostCache = &pool_->hostCache();
        vod.encoding = &pool_->encoding();
        vod.lights = &lights;
        vod.store = store_;
        vod.maxOpacity = [this, scale = double(fp.decode.y) * valueUnit_](double lo, double hi) {
            // A table cell on each side (the table interpolates its entries)
            // and 1/255 of the decoded range, at least one decoding quantum
            // of either atlas format.
            const double pad = (tfHi_ - tfLo_) / double(gpu::kTfTableSize - 1) + std::abs(scale) / 255.0;
            return tf_.maxOpacity(lo - pad, hi + pad);
        };
        vod.opacity = [this](double v) { return tf_.evaluate(v).a; };
        if (cacheFile_ && digestOf_ != store_) {
            storeDigest_ = illumination::storeDigest(*store_);
            digestOf_ = store_;
        }
        vod.cacheFile = cacheFile_;
        vod.storeDigest = storeDigest_;
        vod.volumeKey = volumeKey_;
        updateSeconds = cache->update(vod, s.params);
        cache->bind(*pipe);
    }

    FrameResult r;
    r.width = s.width;
    r.height = s.height;
    r.rgba.resize(pixels * 4);
    r.samples.resize(pixels);
    // A technique's fixed passes (path's samples in batches), then, for the
    // ray caster, as many more as rays paused at lavapipe's loop limit.
    const uint32_t passes = std::max(1u, s.technique->framePasses(s.params));
    for (uint32_t row0 = 0; row0 < s.height; row0 += tileRows) {
        const uint32_t rows = std::min(tileRows, s.height - row0);
        for (uint32_t pass = 0;; ++pass) {
            fp.tile = {row0, rows, pass, passes};
            params.upload(std::as_bytes(std::span(&fp, 1)));
            auto t0 = std::chrono::steady_clock::now();
            ctx_.submitAndWait([&](VkCommandBuffer cmd) {
                // The requests gather over every band of the frame; the
                // paused count is this pass's.
                if (row0 == 0 && pass == 0) vkCmdFillBuffer(cmd, pool_->requests().handle(), 0, VK_WHOLE_SIZE, 0);
                vkCmdFillBuffer(cmd, fb.rayState.handle(), 0, 4, 0);
                // ... and a later pass reads what the one before wrote.
                VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
                b.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_SHADER_WRITE_BIT;
                b.dstAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_SHADER_READ_BIT;
                vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                                     VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &b, 0, nullptr, 0, nullptr);
                pipe->dispatch(cmd, (s.width + gpu::kWorkgroupSize - 1) / gpu::kWorkgroupSize,
                               (rows + gpu::kWorkgroupSize - 1) / gpu::kWorkgroupSize, 1);
                shaderWritesToHost(cmd);
            });
            r.frameSeconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            uint32_t paused = 0;
            fb.rayState.download(std::as_writable_bytes(std::span(&paused, 1)));
            r.passes = std::max(r.passes, pass + 1);
            if (pass + 1 >= passes && paused == 0) break;
            // Each pass takes every paused row tens of thousands of loop
            // iterations further: a frame that does not end is a bug.
            if (pass >= 100000) throw std::logic_error("Renderer::render: rays still paused after 100000 passes");
        }
        const size_t first = size_t(row0) * s.width, n = size_t(rows) * s.width;
        out.download(std::as_writable_bytes(std::span(r.rgba).subspan(first * 4, n * 4)));
        samples.download(std::as_writable_bytes(std::span(r.samples).subspan(first, n)));
    }
    for (uint32_t n : r.samples) r.samplesTotal += n;
    r.uploadSeconds = pool_->buildSeconds();
    auto ts = std::chrono::steady_clock::now();
    r.feedback = pool_->service();
    r.serviceSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
    r.bricksResident = pool_->pool().resident();
    r.deviceBytes = pool_->deviceBytes() + tfTable_.bytes() + params.size() + fb.lights.size() + out.size() + samples.size() +
                    fb.rayState.size();
    r.level = pool_->level();
    r.device = ctx_.deviceDescription();
    r.technique = std::string(s.technique->name());
    r.firstFrameSeconds = r.totalSeconds = r.frameSeconds;
    r.updateSeconds = updateSeconds;
    if (cache) {
        r.cacheBytes = cache->bytes();
        r.cacheBricks = cache->bricks();
        r.cacheRefining = cache->refining();
        r.cacheFigures = cache->figures();
        r.cachePassSeconds = cache->passSeconds();
        r.deviceBytes += cache->bytes();
    }
    r.converged = r.feedback.wanted == 0 && !r.cacheRefining;
    return r;
}

Renderer::FrameBuffers& Renderer::frameBuffers(uint64_t tilePixels, size_t lights) {
    if (frame_ && frame_->tilePixels == tilePixels && frame_->lightCount >= lights) return *frame_;
    const uint64_t lightBytes = std::max<size_t>(lights, frame_ ? frame_->lightCount : 0) * sizeof(gpu::Light);
    frame_.reset();  // the old buffers' bytes go back first
    const uint64_t bytes = sizeof(gpu::FrameParams) + lightBytes + (tilePixels + 1) * 24;
    auto res = pool_->memory().reserve(bytes, "frame buffers");
    if (!res)
        throw streaming::BudgetError("a frame of " + std::to_string(tilePixels) + " pixels needs " +
                                     sparse::formatBytes(bytes) + " of device buffers, the memory budget has " +
                                     sparse::formatBytes(pool_->memory().available()) + " left");
    const VkBufferUsageFlags ssbo = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    auto& fb = frame_.emplace();
    fb.bytes = std::move(*res);
    fb.tilePixels = tilePixels;
    fb.lightCount = lightBytes / sizeof(gpu::Light);
    fb.params = gpu::Buffer(ctx_, sizeof(gpu::FrameParams), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device,
                            "frame buffers");
    fb.lights = gpu::Buffer(ctx_, lightBytes, ssbo, gpu::MemoryUse::Device, "frame buffers");
    fb.out = gpu::Buffer(ctx_, tilePixels * 16, ssbo, gpu::MemoryUse::Readback, "frame buffers");
    fb.samples = gpu::Buffer(ctx_, tilePixels * 4, ssbo, gpu::MemoryUse::Readback, "frame buffers");
    fb.rayState = gpu::Buffer(ctx_, (tilePixels + 1) * 4, ssbo, gpu::MemoryUse::Readback, "frame buffers");
    return fb;
}

void Renderer::volumeParams(gpu::FrameParams& fp) const {
    const sparse::StoreInfo& info = store_->info();
    const auto& enc = pool_->encoding();
    const auto& layout = pool_->pool().layout();
    // The atlas is UNORM: a texel fetch returns code / maxCode.
    fp.decode = {float(enc.offset / valueUnit_), float(enc.scale * enc.maxCode() / valueUnit_), 0, 0};
    // Table coordinate of data value v: entry i (value tfLo + i * (tfHi - tfLo) / (N - 1))
    // has its texel centre at (i + 0.5) / N.
    const double n = gpu::kTfTableSize;
    const double lo = tfLo_ / valueUnit_, hi = tfHi_ / valueUnit_;
    const double tfScale = hi > lo ? (n - 1) / (n * (hi - lo)) : 0.0;
    fp.tfMap = {float(tfScale), float(0.5 / n - lo * tfScale), 0, 0};
    fp.volumeDims = {uint32_t(info.dims[0]), uint32_t(info.dims[1]), uint32_t(info.dims[2]), info.brickSize};
    const auto& pd = pool_->pool().pageDims();
    fp.pageDims = {pd[0], pd[1], pd[2], 0};
    fp.atlasLayout = {layout.log2GridX, layout.log2GridY, layout.slotEdge, uint32_t(layout.format)};
    for (size_t l = 0; l < info.levels.size() && l < gpu::kMaxLevels; ++l)
        fp.levelDims[l] = {uint32_t(info.levels[l].dims[0]), uint32_t(info.levels[l].dims[1]),
                           uint32_t(info.levels[l].dims[2]), 0};
}

gpu::ComputePipeline& Renderer::pipeline(const std::string& shader, std::vector<uint32_t> storageBindings, bool blend,
                                         const std::vector<gpu::BindingSpec>& extra, const std::vector<uint32_t>& constants) {
    std::vector<uint32_t> spec = {blend ? 1u : 0u};
    spec.insert(spec.end(), constants.begin(), constants.end());
    std::vector<gpu::BindingSpec> b = {{0, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER},
                                       {2, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER},
                                       {8, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER}};
    for (uint32_t i : storageBindings) b.push_back({i, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER});
    b.insert(b.end(), extra.begin(), extra.end());
    return pipelines_.get(ctx_, shader, b, spec);
}

std::vector<float> Renderer::probe(std::span<const glm::vec3> positions) {
    if (!pool_) throw std::logic_error("Renderer::probe before setVolume");
    std::vector<float> values(positions.size());
    if (positions.empty()) return values;
    gpu::FrameParams fp{};
    volumeParams(fp);
    fp.image = {uint32_t(positions.size()), 1, uint32_t(tf_.points().size()), 0};
    std::vector<gpu::vec4> pts;
    for (const auto& p : positions) pts.push_back({p.x, p.y, p.z, 0});
    const VkBufferUsageFlags ssbo = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
    gpu::Buffer params(ctx_, sizeof(fp), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, gpu::MemoryUse::Device, gpu::kPassParameters);
    params.upload(std::as_bytes(std::span(&fp, 1)));
    gpu::Buffer in(ctx_, pts.size() * sizeof(gpu::vec4), ssbo, gpu::MemoryUse::Device, gpu::kPassParameters);
    in.upload(std::as_bytes(std::span(pts)));
    gpu::Buffer out(ctx_, pts.size() * sizeof(gpu::vec4), ssbo, gpu::MemoryUse::Readback, gpu::kPassParameters);
    gpu::ComputePipeline& pipe = pipeline("probe", {1, 4, 6, 7}, true);
    pipe.bind(0, params);
    pipe.bind(1, pool_->pageTable());
    pipe.bind(4, out);
    pipe.bind(6, pool_->requests());
    pipe.bind(7, in);
    pipe.bind(2, tfTable_);
    pipe.bind(8, pool_->atlas());
    ctx_.submitAndWait([&](VkCommandBuffer cmd) {
        pipe.dispatch(cmd, uint32_t((positions.size() + 63) / 64), 1, 1);
        shaderWritesToHost(cmd);
    });
    std::vector<gpu::vec4> res(pts.size());
    out.download(std::as_writable_bytes(std::span(res)));
    for (size_t i = 0; i < res.size(); ++i) values[i] = res[i].z > 0 ? float(res[i].x * valueUnit_) : std::nanf("");
    return values;
}

FrameResult Renderer::renderConverged(const FrameSettings& s, uint32_t maxFrames,
                                      const std::function<void(const FrameResult&)>& onFrame) {
    auto t0 = std::chrono::steady_clock::now();
    double first = 0;
    for (uint32_t f = 1;; ++f) {
        FrameResult r = render(s);
        const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (f == 1) first = now - r.serviceSeconds;  // the first image existed before its loads
        r.frames = f;
        r.firstFrameSeconds = first;
        r.totalSeconds = now;
        // Converged: every visible brick a ray entered was there at its
        // selected level (nothing wanted), and the cache is no coarse first
        // version; or nothing more can be loaded.
        r.converged = r.feedback.wanted == 0 && !r.cacheRefining;
        const bool stuck = r.feedback.wanted > 0 && r.feedback.loaded == 0;
        if (onFrame) onFrame(r);
        if (r.converged || stuck || f >= maxFrames) return r;
    }
}

}  // namespace svi::render
