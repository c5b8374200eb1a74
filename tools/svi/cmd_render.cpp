// svi render [STORE] -o out.png|out.exr: ray-casts a store (or, without one,
// the built-in default scene) on a Vulkan device. docs/rendering.md is the manual.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_common.h"
#include "illumination/technique.h"
#include "render/context.h"
#include "render/image_io.h"
#include "render/renderer.h"
#include "sparse/errors.h"
#include "sparse/scenes.h"
#include "sparse/store.h"
#include "streaming/memory_budget.h"

namespace svi::cli {

namespace {

struct RenderArgs {
    std::string store, output = "svi-render.png", tf, technique = "phong", size = "512x512";
    std::vector<std::string> lights;
    std::string camera = "perspective", eye, target, up, view, background = "0,0,0", material, device, stats, budget;
    std::string memory, deviceMemory, dumpCache;  // issue 4: the ledger and its state
    bool stream = false;
    uint32_t maxFrames = 64, maxLoadsPerFrame = 0;
    std::string scene = sparse::kDefaultScene;
    uint64_t sceneSize = 128;
    double fov = 30, orthoHeight = 0, step = 0.5, zoom = 1;
    uint32_t level = 0, repeat = 1;
};

glm::dvec3 parseVec3(const std::string& text, const std::string& field) {
    glm::dvec3 v;
    std::stringstream ss(text);
    std::string part;
    for (int i = 0; i < 3; ++i) {
        if (!std::getline(ss, part, ','))
            throw InputError("", field, "'" + text + "' needs three comma-separated numbers");
        try {
            size_t used = 0;
            v[i] = std::stod(part, &used);
            if (used != part.size()) throw std::invalid_argument(part);
        } catch (const std::exception&) {
            throw InputError("", field, "'" + text + "': '" + part + "' is not a number");
        }
    }
    if (std::getline(ss, part, ',')) throw InputError("", field, "'" + text + "' has more than three numbers");
    return v;
}

void parseSize(const std::string& text, uint32_t& w, uint32_t& h) {
    unsigned a = 0, b = 0;
    char x = 0, extra = 0;
    if (std::sscanf(text.c_str(), "%u%c%u%c", &a, &x, &b, &extra) != 3 || (x != 'x' && x != 'X') || a == 0 || b == 0 ||
        a > 16384 || b > 16384)
        throw InputError("", "--size", "'" + text + "': expected WxH with 1..16384 pixels per side, e.g. 512x512");
    w = a;
    h = b;
}

int listDevices() {
    auto r = render::Context::listDevices();
    if (!r) {
        std::fprintf(stderr, "svi: no Vulkan device: %s\n", r.error().text().c_str());
        return kFailure;
    }
    if (r.value().empty()) {
        std::fprintf(stderr, "svi: no Vulkan device found (install mesa-vulkan-drivers for lavapipe)\n");
        return kFailure;
    }
    for (const auto& d : r.value())
        std::printf("%s%s%s\n", d.describe().c_str(), d.suitable ? "" : ": unusable, ", d.suitable ? "" : d.reason.c_str());
    return kOk;
}

std::string fmt(double v) {
    std::ostringstream o;
    o.precision(6);
    o << v;
    return o.str();
}

int runRender(const RenderArgs& a) {
    if (a.device == "list") return listDevices();

    // Validate every argument before any expensive work.
    const illumination::Technique& technique = illumination::findTechnique(a.technique);
    render::FrameSettings fs;
    fs.technique = &technique;
    parseSize(a.size, fs.width, fs.height);
    for (const auto& l : a.lights) fs.lights.push_back(illumination::parseLight(l));
    fs.stepVoxels = a.step;
    if (!(a.step > 0)) throw InputError("", "--step", "must be positive");
    fs.background = parseVec3(a.background, "--background");
    if (!a.material.empty()) {
        std::stringstream ss(a.material);
        std::string p;
        double m[4];
        for (int i = 0; i < 4; ++i) {
            if (!std::getline(ss, p, ',')) throw InputError("", "--material", "expected ka,kd,ks,shininess");
            try { m[i] = std::stod(p); } catch (const std::exception&) {
                throw InputError("", "--material", "'" + p + "' is not a number");
            }
            if (!(m[i] >= 0)) throw InputError("", "--material", "'" + p + "' must be >= 0");
        }
        fs.material = {m[0], m[1], m[2], m[3]};
    }
    if (a.camera != "perspective" && a.camera != "orthographic")
        throw InputError("", "--camera", "'" + a.camera + "' (valid: perspective, orthographic)");
    const std::string ext = std::filesystem::path(a.output).extension().string();
    if (ext != ".png" && ext != ".exr") throw InputError(a.output, "-o", "the output must end in .png or .exr");
    std::optional<uint32_t> deviceIndex;
    if (!a.device.empty()) {
        try {
            size_t used = 0;
            deviceIndex = uint32_t(std::stoul(a.device, &used));
            if (used != a.device.size()) throw std::invalid_argument(a.device);
        } catch (const std::exception&) {
            throw InputError("", "--device", "'" + a.device + "' is neither a device index nor 'list'");
        }
    }
    if (!a.budget.empty() && !a.deviceMemory.empty())
        throw InputError("", "--budget", "is the old name of --device-memory; give one of them");
    const uint64_t budget = !a.deviceMemory.empty() ? sparse::parseByteSize(a.deviceMemory, "--device-memory")
                            : a.budget.empty()     ? 0
                                                   : sparse::parseByteSize(a.budget, "--budget");
    const uint64_t memoryLimit = a.memory.empty() ? 0 : sparse::parseByteSize(a.memory, "--memory");
    if (!a.memory.empty() && memoryLimit == 0) throw InputError("", "--memory", "must be positive");
    if (a.maxFrames == 0) throw InputError("", "--max-frames", "must be at least 1");
    // A budget means the data may not fit: stream it (ray-guided, refining).
    const bool stream = a.stream || memoryLimit != 0;

    // The store, or the default scene converted into a temporary one.
    std::string storePath = a.store;
    std::filesystem::path tempStore;
    struct Cleanup {
        std::filesystem::path p;
        ~Cleanup() { if (!p.empty()) std::filesystem::remove(p); }
    } cleanup;
    if (storePath.empty()) {
        tempStore = std::filesystem::temp_directory_path() /
                    ("svi-default-scene-" + std::to_string(::getpid()) + ".vdb");
        auto src = sparse::makeScene(a.scene, a.sceneSize);
        removeOnInterrupt(tempStore.string());
        sparse::writeStore(*src, tempStore.string());
        cleanup.p = tempStore;
        storePath = tempStore.string();
        std::fprintf(stderr, "svi render: no store given, rendering the built-in scene '%s' (%llu^3)\n", a.scene.c_str(),
                     (unsigned long long)a.sceneSize);
    }
    auto store = sparse::Store::open(storePath);
    const auto& info = store->info();
    std::string tfArg = a.tf.empty() ? (a.store.empty() ? "phantom" : "grayscale") : a.tf;
    auto tf = render::TransferFunction::fromArgument(tfArg, info.valueRange);

    const auto geo = render::geometryOf(info);
    const auto proj = a.camera == "orthographic" ? render::Projection::Orthographic : render::Projection::Perspective;
    // --view and --zoom move the framed camera without the user working out
    // world positions: a data set whose slices run along z (most CT and MRI)
    // wants another side and up vector than the default's.
    glm::dvec3 view = a.view.empty() ? render::kDefaultViewDirection : parseVec3(a.view, "--view");
    if (!(glm::length(view) > 0)) throw InputError("", "--view", "the view direction is zero");
    if (!(a.zoom > 0)) throw InputError("", "--zoom", "must be positive");
    fs.camera = render::frameBox(geo.boxMin, geo.boxMax, proj, view, a.fov);
    if (!a.up.empty()) fs.camera.up = parseVec3(a.up, "--up");
    fs.camera.eye = fs.camera.target + (fs.camera.eye - fs.camera.target) / a.zoom;
    fs.camera.orthoHeight /= a.zoom;
    if (!a.eye.empty()) fs.camera.eye = parseVec3(a.eye, "--eye");
    if (!a.target.empty()) fs.camera.target = parseVec3(a.target, "--target");
    if (a.orthoHeight > 0) fs.camera.orthoHeight = a.orthoHeight;
    if (a.repeat < 1) throw InputError("", "--repeat", "must be at least 1");
    fs.camera.validate();

    render::ContextOptions co;
    co.deviceIndex = deviceIndex;
    auto ctxResult = render::Context::create(co);
    if (!ctxResult) {
        const auto& e = ctxResult.error();
        if (deviceIndex && !e.noDevice && e.result == VK_SUCCESS) throw InputError("", "--device", e.text());
        std::fprintf(stderr, "svi: %s%s\n", e.noDevice ? "no Vulkan device: " : "Vulkan set-up failed: ", e.text().c_str());
        return kFailure;
    }
    auto& ctx = *ctxResult.value();
    std::fprintf(stderr, "svi render: device %s\n", ctx.deviceDescription().c_str());
    for (const auto& d : ctx.reports())
        if (d.index != ctx.chosen().index) std::fprintf(stderr, "svi render:   not used %s: %s\n", d.describe().c_str(), d.reason.c_str());

    // The ledger: everything the caches, the pool and the frame hold.
    streaming::MemoryBudget ledger(memoryLimit);
    render::Renderer renderer(ctx);
    render::PoolOptions po;
    po.level = a.level;
    po.budgetBytes = budget;
    po.memory = &ledger;
    po.stream = stream;
    po.maxLoadsPerFrame = a.maxLoadsPerFrame;
    // The frame buffers come after the pool: hold their bytes back (+ 1 MiB
    // for the transfer function, lights and parameters).
    po.reserveBytes = uint64_t(fs.width) * fs.height * 40 + (1u << 20);
    po.log = [](const std::string& m) { std::fprintf(stderr, "svi render: %s\n", m.c_str()); };
    render::FrameResult r;
    try {
        renderer.setVolume(*store, tf, po);
        // Streaming refines over frames until the rays find every brick they
        // enter at its selected level; resident, the first frame is final.
        r = renderer.renderConverged(fs, stream ? a.maxFrames : 1, [&](const render::FrameResult& f) {
            if (stream)
                std::fprintf(stderr, "svi render: frame %u: %.3f s, %llu bricks entered, %llu at their level, %llu loaded, %llu evicted\n",
                             f.frames, f.frameSeconds, (unsigned long long)f.feedback.touched,
                             (unsigned long long)f.feedback.satisfied, (unsigned long long)f.feedback.loaded,
                             (unsigned long long)f.feedback.evicted);
        });
    } catch (const streaming::BudgetError& e) {
        throw InputError("", a.memory.empty() ? "--device-memory" : "--memory", e.what());
    }
    auto& pool = renderer.pool();
    for (const auto& c : pool.corruptReports()) std::fprintf(stderr, "svi render: corrupt brick treated as missing: %s\n", c.c_str());
    if (stream)
        std::fprintf(stderr, "svi render: %s after %u frames; peak accounted %s of %s\n",
                     r.converged ? "converged" : "not converged", r.frames, sparse::formatBytes(ledger.peak()).c_str(),
                     memoryLimit ? sparse::formatBytes(memoryLimit).c_str() : "unlimited");
    // Achieved quality: which level the visible regions are rendered from.
    nlohmann::json quality;
    {
        const auto& sel = pool.selection();
        uint64_t regions = 0;
        for (uint64_t n : sel.regionsPerLevel) regions += n;
        nlohmann::json frac = nlohmann::json::object(), bricks = nlohmann::json::object();
        std::string text;
        for (size_t l = 0; l < sel.regionsPerLevel.size(); ++l) {
            if (!sel.regionsPerLevel[l]) continue;
            const double f = double(sel.regionsPerLevel[l]) / double(regions);
            frac[std::to_string(l)] = f;
            bricks[std::to_string(l)] = sel.bricksPerLevel[l];
            char buf[64];
            std::snprintf(buf, sizeof buf, "%s%.1f%% at level %zu", text.empty() ? "" : ", ", 100 * f, l);
            text += buf;
        }
        const bool full = !sel.limitedByBudget && (regions == 0 || sel.regionsPerLevel[a.level] == regions);
        quality = {{"full_quality", full}, {"limited_by_budget", sel.limitedByBudget},
                   {"fraction_of_visible_regions_per_level", frac}, {"bricks_per_level", bricks},
                   {"finest_level_requested", a.level}};
        if (regions)
            std::fprintf(stderr, "svi render: quality: %s%s\n", text.c_str(),
                         sel.limitedByBudget ? " (the budget cannot hold full quality: finer levels did not fit)" : "");
    }
    if (!a.dumpCache.empty()) {
        std::ofstream os(a.dumpCache);
        if (!os) throw IoError("cannot write " + a.dumpCache);
        os << pool.dumpJson() << "\n";
    }
    // --repeat renders the same frame again: the first frame on a device can
    // include one-off costs (shader compilation on first dispatch, page
    // faults on fresh buffers), so benchmarks report the fastest frame too.
    std::vector<double> frameTimes = {r.frameSeconds};
    for (uint32_t i = 1; i < a.repeat; ++i) {
        r = renderer.render(fs);
        frameTimes.push_back(r.frameSeconds);
    }
    const double fastest = *std::min_element(frameTimes.begin(), frameTimes.end());

    std::fprintf(stderr,
                 "svi render: %ux%u %s, level %u, %llu bricks resident, %s on the device, frame %.3f s, "
                 "%llu samples (%.1f M/s), pool build %.3f s\n",
                 r.width, r.height, r.technique.c_str(), r.level, (unsigned long long)r.bricksResident,
                 sparse::formatBytes(r.deviceBytes).c_str(), r.frameSeconds, (unsigned long long)r.samplesTotal,
                 r.samplesTotal / std::max(r.frameSeconds, 1e-9) / 1e6, r.uploadSeconds);

    std::string lightsText;
    for (const auto& l : render::effectiveLights(fs)) lightsText += (lightsText.empty() ? "" : " ") + illumination::describe(l);
    if (ext == ".exr") {
        std::map<std::string, std::string> attrs = {
            {"svi:technique", r.technique},
            {"svi:camera", fs.camera.describe()},
            {"svi:device", r.device},
            {"svi:frameSeconds", fmt(r.frameSeconds)},
            {"svi:poolBuildSeconds", fmt(r.uploadSeconds)},
            {"svi:samples", std::to_string(r.samplesTotal)},
            {"svi:store", a.store.empty() ? "built-in scene " + a.scene + " " + std::to_string(a.sceneSize) : a.store},
            {"svi:transferFunction", tfArg},
            {"svi:lights", lightsText},
            {"svi:stepVoxels", fmt(fs.stepVoxels)},
            {"svi:level", std::to_string(r.level)},
            {"svi:background", a.background},
        };
        render::writeExr(a.output, r.width, r.height, r.rgba, attrs);
    } else {
        render::writePng(a.output, r.width, r.height, r.rgba, fs.background);
    }
    std::fprintf(stderr, "svi render: wrote %s\n", a.output.c_str());

    if (!a.stats.empty()) {
        nlohmann::json j = {
            {"device", r.device},
            {"image", {{"width", r.width}, {"height", r.height}}},
            {"technique", r.technique},
            {"frame_seconds", r.frameSeconds},
            {"pool_build_seconds", r.uploadSeconds},
            {"samples_taken", r.samplesTotal},
            {"samples_per_second", r.samplesTotal / std::max(r.frameSeconds, 1e-9)},
            {"frame_seconds_all", frameTimes},
            {"frame_seconds_min", fastest},
            {"samples_per_second_max", r.samplesTotal / std::max(fastest, 1e-9)},
            {"bricks_resident", r.bricksResident},
            {"bytes_on_device", r.deviceBytes},
            {"level", r.level},
            {"camera", fs.camera.describe()},
            {"transfer_function", tfArg},
            {"store", a.store},
        };
        const auto rc = store->cacheStats();
        const auto hc = pool.hostCache().stats();
        const auto& tot = pool.totals();
        nlohmann::json owners = nlohmann::json::object();
        for (const auto& [name, bytes] : ledger.peakByOwner()) owners[name] = bytes;
        j["streaming"] = stream;
        j["frames"] = r.frames;
        j["converged"] = r.converged;
        j["first_frame_seconds"] = r.firstFrameSeconds;
        j["total_seconds"] = r.totalSeconds;
        j["memory"] = {{"limit_bytes", memoryLimit},
                       {"device_memory_bytes", budget},
                       {"device_counts_as_host", pool.deviceIsHostMemory()},
                       {"peak_accounted_bytes", ledger.peak()},
                       {"peak_accounted_by_owner", owners},
                       {"peak_rss_bytes", peakResidentBytes()}};
        j["bytes_read"] = {{"file_bytes", rc.bytesRead}, {"decoded_brick_bytes", hc.bytesLoaded},
                           {"chunks_opened", rc.chunksOpened}, {"chunks_dropped", rc.chunksDropped}};
        j["requests"] = {{"bricks_entered", tot.touched}, {"at_selected_level", tot.satisfied},
                         {"hit_rate", tot.touched ? double(tot.satisfied) / double(tot.touched) : 1.0}};
        j["bricks_loaded"] = tot.loads;
        j["evictions"] = tot.evictions;
        j["host_cache"] = {{"hits", hc.hits}, {"misses", hc.misses}, {"evictions", hc.evictions},
                           {"hit_rate", hc.hits + hc.misses ? double(hc.hits) / double(hc.hits + hc.misses) : 1.0}};
        j["corrupt_bricks"] = pool.corruptReports();
        j["quality"] = quality;
        std::ofstream os(a.stats);
        if (!os) throw IoError("cannot write " + a.stats);
        os << j.dump(2) << "\n";
    }
    auto messages = ctx.validationMessages();
    for (const auto& m : messages) std::fprintf(stderr, "svi render: validation %s\n", m.c_str());
    return kOk;
}

}  // namespace

void addRender(CLI::App& app, Commands& commands) {
    auto args = std::make_shared<RenderArgs>();
    CLI::App* c = app.add_subcommand("render", "Render a store (or the built-in default scene) to an image");
    c->add_option("STORE", args->store, "store (.vdb) to render; none: the built-in scene (--scene)");
    c->add_option("-o,--output", args->output, "output image, .png (8-bit sRGB) or .exr (linear float RGBA)")
        ->capture_default_str();
    c->add_option("--tf", args->tf, "transfer function: a preset (" + [] {
        std::string s;
        for (const auto& n : render::TransferFunction::presetNames()) s += (s.empty() ? "" : ", ") + n;
        return s;
    }() + ") or a .json file (docs/transfer-function.md); default phantom for the built-in scene, else grayscale");
    c->add_option("--technique", args->technique, "illumination technique: " + illumination::techniqueNames())
        ->capture_default_str();
    c->add_option("--light", args->lights, "dir:X,Y,Z (direction light travels) or point:X,Y,Z [:INTENSITY]; repeatable");
    c->add_option("--size", args->size, "image size WxH")->capture_default_str();
    c->add_option("--camera", args->camera, "perspective or orthographic")->capture_default_str();
    c->add_option("--eye", args->eye, "eye position X,Y,Z (world); default frames the volume");
    c->add_option("--target", args->target, "look-at point X,Y,Z; default the volume centre");
    c->add_option("--up", args->up, "up vector X,Y,Z; default 0,1,0");
    c->add_option("--view", args->view, "direction X,Y,Z from the volume centre towards the default eye (framing kept); "
                                        "default 0.55,0.4,1");
    c->add_option("--zoom", args->zoom, "move the framed eye closer (> 1) or farther (< 1)")->capture_default_str();
    c->add_option("--repeat", args->repeat, "render the frame N times; --stats lists every frame time and the fastest")
        ->capture_default_str();
    c->add_option("--fov", args->fov, "vertical field of view in degrees (perspective)")->capture_default_str();
    c->add_option("--ortho-height", args->orthoHeight, "image height in world units (orthographic)");
    c->add_option("--step", args->step, "ray step in units of the smallest voxel spacing")->capture_default_str();
    c->add_option("--level", args->level, "finest store level to render")->capture_default_str();
    c->add_option("--memory", args->memory,
                  "memory budget (e.g. 512M) for caches, brick pool and frame; on a CPU device (lavapipe) device "
                  "memory counts too. Streams: refines over frames; coarser levels when the bricks do not fit");
    c->add_option("--device-memory", args->deviceMemory, "bytes for the device brick atlas at most (e.g. 256M)");
    c->add_option("--budget", args->budget, "old name of --device-memory");
    c->add_flag("--stream", args->stream, "stream bricks as rays request them (implied by --memory)");
    c->add_option("--max-frames", args->maxFrames, "streaming: frames rendered at most while refining")->capture_default_str();
    c->add_option("--max-loads", args->maxLoadsPerFrame, "streaming: bricks loaded between two frames at most (0: all requested)")
        ->capture_default_str();
    c->add_option("--dump-cache", args->dumpCache, "write the brick pool, page table, host cache and ledger state as JSON");
    c->add_option("--background", args->background, "background colour R,G,B (linear) for PNG output")->capture_default_str();
    c->add_option("--material", args->material, "phong: ka,kd,ks,shininess (default 0.25,0.75,0.35,32)");
    c->add_option("--device", args->device, "device index, or 'list' to list the devices");
    c->add_option("--stats", args->stats, "write what the render did as JSON");
    c->add_option("--scene", args->scene, "built-in scene when no STORE is given")->capture_default_str();
    c->add_option("--scene-size", args->sceneSize, "voxels per side of the built-in scene")->capture_default_str();
    commands.push_back({c, [args] { return runRender(*args); }});
}

}  // namespace svi::cli
