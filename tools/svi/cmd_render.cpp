// svi render [STORE] -o out.png|out.exr: ray-casts a store (or, without one,
// the built-in default scene) on a Vulkan device. docs/rendering.md is the manual.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "cli_common.h"
#include "illumination/cache_file.h"
#include "illumination/spherical_harmonics.h"
#include "illumination/technique.h"
#include "gpu/context.h"
#include "render/image_compare.h"
#include "render/image_io.h"
#include "render/progressive.h"
#include "render/quality.h"
#include "render/renderer.h"
#include "sparse/errors.h"
#include "sparse/number_list.h"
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
    std::string cache = "off";  // off, on (the cache file beside the store) or a cache file's path
    bool stream = false;
    uint32_t maxFrames = 64, maxLoadsPerFrame = 0;
    std::string scene = sparse::kDefaultScene;
    uint64_t sceneSize = 128;
    // Numbers read by sparse::parseNumber, so that every option refuses
    // trailing text, NaN and inf with the same message.
    std::string fov = "30", orthoHeight, step = "0.5", zoom = "1", lodTolerance = "0", terminateBelow = "0.0001";
    uint32_t level = 0, repeat = 1;
    // lao (illumination::AoParams)
    std::string aoRadius = "4", aoOffset = "0.5", aoStep = "1", aoDirections = "16", aoForm = "volumetric", aoSpacing = "1";
    std::string aoFar = "0", aoFarLevel = "1";
    std::string phongGradient = "sample";
    bool aoProgressive = false, shProgressive = false;
    // pwi (illumination::PwiParams)
    std::string pwiSegment = "8", pwiStep = "0.5", pwiScatter = "0";
    // path (illumination::PathParams)
    std::string spp = "64", bounces = "8", seed = "0", phaseG = "0", targetError, maxSpp = "65536";
    // sh (illumination::ShParams)
    std::string shBands = "3", shRadius = "8", shStep = "1", shDirections = "64", shSpacing = "4", shPrecision = "16";
    std::string shVisibility = "global", env;
    // --quality auto (render/quality.h)
    std::string quality = "fixed", error, time;
};

// A whole number in [lo, hi], read by sparse::parseNumber.
uint32_t whole(const std::string& text, const std::string& field, double lo, double hi) {
    const double v = sparse::parseNumber(text, field);
    if (v != std::floor(v) || v < lo || v > hi)
        throw InputError("", field, "'" + text + "' is not a whole number from " + std::to_string(uint64_t(lo)) + " to " +
                                        std::to_string(uint64_t(hi)));
    return uint32_t(v);
}

// Limits of the options (docs/rendering.md, Options).
//
// --step floor: at most 64 segments per Δref of ray path. A ray along the
// diagonal of a 1024³ store (1774 Δref) then takes at most about 114 000
// samples, 128 times the default step's; a smaller step only multiplies the
// cost (1e-9 would be a billion segments per voxel, a frame that never ends).
constexpr double kMinStep = 1.0 / 64;
// --step ceiling: at 10^6 Δref every ray through a store of up to 577 000
// voxels a side is one segment already; the cap keeps step·Δref finite in the
// shader's 32-bit floats.
constexpr double kMaxStep = 1e6;
constexpr uint32_t kMaxImageSide = 16384;
// --zoom: a million-fold either way at most. Closer, the framed eye sits within
// a millionth of a radius of the centre; farther, placeCamera's eye-distance
// bound refuses it anyway.
constexpr double kMinZoom = 1e-6, kMaxZoom = 1e6;
// The built-in scene is generated again for every render; a larger one is
// better written once with `svi generate` and rendered as a store.
constexpr uint64_t kMaxSceneSize = 1024;

std::string fmt(double v) {
    std::ostringstream o;
    o.precision(6);
    o << v;
    return o.str();
}

bool withinWorld(const glm::dvec3& v) {
    return std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)}) <= sparse::kMaxWorldCoordinate;
}

glm::dvec3 parseVec3(const std::string& text, const std::string& field) {
    const auto v = sparse::parseNumbers<3>(text, field, "X,Y,Z");
    return {v[0], v[1], v[2]};
}

// A world position (--eye, --target): three finite numbers within float range.
glm::dvec3 parsePosition(const std::string& text, const std::string& field) {
    const glm::dvec3 v = parseVec3(text, field);
    if (!withinWorld(v))
        throw InputError("", field, "'" + text + "': a coordinate is beyond " + sparse::kMaxWorldCoordinateText);
    return v;
}

// A direction (--up, --view): not zero; returned with unit length, scaled by
// its largest component first so that 1e300,0,0 does not overflow.
glm::dvec3 parseDirection(const std::string& text, const std::string& field) {
    glm::dvec3 v = parseVec3(text, field);
    const double m = std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)});
    if (!(m > 0)) throw InputError("", field, "'" + text + "': the direction is the zero vector");
    v /= m;
    return v / glm::length(v);
}

void parseSize(const std::string& text, uint32_t& w, uint32_t& h) {
    auto bad = [&] {
        return InputError("", "--size", "'" + text + "': expected WxH with 1.." + std::to_string(kMaxImageSide) +
                                            " pixels per side, e.g. 512x512");
    };
    auto side = [&](std::string_view s) {
        uint32_t v = 0;
        const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
        if (s.empty() || ec != std::errc() || end != s.data() + s.size() || v == 0 || v > kMaxImageSide) throw bad();
        return v;
    };
    const size_t x = text.find_first_of("xX");
    if (x == std::string::npos) throw bad();
    w = side(std::string_view(text).substr(0, x));
    h = side(std::string_view(text).substr(x + 1));
}

// Every option parsed and checked: pure (no file read, no device started), so
// that bad input exits 2 at once and names its option. The camera is placed
// later, from the store's box (placeCamera).
struct RenderPlan {
    render::FrameSettings fs;
    double autoError = 0, autoTime = 0;    // --quality auto: the target error or time; both 0: fixed
    double targetError = 0;                // path --target-error: batches of --spp until the estimate reaches it; 0: one frame
    uint32_t maxSpp = 0;                   // path --target-error: the samples per pixel at most
    std::string ext;                       // ".png" or ".exr"
    std::optional<uint32_t> deviceIndex;
    uint64_t deviceMemory = 0, memoryLimit = 0;  // 0: unlimited
    bool stream = false;
    render::Projection projection = render::Projection::Perspective;
    double fov = 30, zoom = 1;
    std::optional<double> orthoHeight;
    glm::dvec3 view = render::kDefaultViewDirection;
    std::optional<glm::dvec3> eye, target, up;
    std::string cacheFile;  // --cache: the file caches keep their bricks in between runs; empty: none
};

RenderPlan planRender(const RenderArgs& a) {
    RenderPlan p;
    render::FrameSettings& fs = p.fs;
    fs.technique = &illumination::findTechnique(a.technique);
    parseSize(a.size, fs.width, fs.height);
    for (const auto& l : a.lights) fs.lights.push_back(illumination::parseLight(l));
    illumination::checkLights(*fs.technique, fs.lights);

    if (a.cache == "on") {
        if (a.store.empty())
            throw InputError("", "--cache", "'on' keeps the caches beside the STORE, and the built-in scene has none; give --cache FILE");
        p.cacheFile = illumination::cacheFileBeside(a.store);
    } else if (a.cache.empty()) {
        throw InputError("", "--cache", "is empty; give off, on or a file");
    } else if (a.cache != "off") {
        p.cacheFile = a.cache;
    }
    fs.stepVoxels = sparse::parseNumber(a.step, "--step");
    if (!(fs.stepVoxels >= kMinStep && fs.stepVoxels <= kMaxStep))
        throw InputError("", "--step", a.step + " is outside [1/64 = 0.015625, 1e6] (units of the smallest voxel spacing)");
    // Early ray termination: a ray stops once its transmittance is below T,
    // which leaves out at most T of the pixel's colour and opacity. The
    // default keeps that under the reference bound (docs/rendering.md); VTK's
    // fixed-point mapper stops at 255/32768 (its 15-bit fixed point), which
    // bench/render-bench.sh matches for a like-for-like row.
    fs.terminateBelow = sparse::parseNumber(a.terminateBelow, "--terminate-below");
    if (!(fs.terminateBelow >= 0 && fs.terminateBelow < 1))
        throw InputError("", "--terminate-below", a.terminateBelow + " is outside [0, 1) (a transmittance)");
    fs.lodTolerance = sparse::parseNumber(a.lodTolerance, "--lod-tolerance");
    if (!(fs.lodTolerance >= 0 && fs.lodTolerance <= 1))
        throw InputError("", "--lod-tolerance", a.lodTolerance + " is outside [0, 1]");

    if (a.phongGradient != "sample" && a.phongGradient != "voxel")
        throw InputError("", "--phong-gradient", "'" + a.phongGradient + "' (valid: sample, voxel)");
    fs.params.phong.voxelGradient = a.phongGradient == "voxel";
    illumination::AoParams& ao = fs.params.ao;
    ao.radius = sparse::parseNumber(a.aoRadius, "--ao-radius");
    ao.offset = sparse::parseNumber(a.aoOffset, "--ao-offset");
    ao.step = sparse::parseNumber(a.aoStep, "--ao-step");
    ao.directions = whole(a.aoDirections, "--ao-directions", 1, 4096);
    ao.spacing = whole(a.aoSpacing, "--ao-spacing", 1, 8);
    ao.far = sparse::parseNumber(a.aoFar, "--ao-far");
    ao.farLevel = whole(a.aoFarLevel, "--ao-far-level", 1, 15);
    if (a.aoForm != "volumetric" && a.aoForm != "dirac")
        throw InputError("", "--ao-form", "'" + a.aoForm + "' (valid: volumetric, dirac)");
    ao.dirac = a.aoForm == "dirac";
    ao.progressive = a.aoProgressive;
    illumination::validate(ao);
    fs.params.pwi.segment = sparse::parseNumber(a.pwiSegment, "--pwi-segment");
    fs.params.pwi.step = sparse::parseNumber(a.pwiStep, "--pwi-step");
    fs.params.pwi.scatter = sparse::parseNumber(a.pwiScatter, "--pwi-scatter");
    illumination::validate(fs.params.pwi);
    fs.params.path.spp = whole(a.spp, "--spp", 1, 1u << 20);
    fs.params.path.bounces = whole(a.bounces, "--bounces", 0, 1024);
    fs.params.path.seed = whole(a.seed, "--seed", 0, 4294967295.0);
    fs.params.phaseG = sparse::parseNumber(a.phaseG, "--phase-g");
    illumination::validate(fs.params.path);
    illumination::validatePhaseG(fs.params.phaseG);
    illumination::ShParams& sh = fs.params.sh;
    sh.bands = whole(a.shBands, "--sh-bands", 2, 4);
    sh.radius = sparse::parseNumber(a.shRadius, "--sh-radius");
    sh.step = sparse::parseNumber(a.shStep, "--sh-step");
    sh.directions = whole(a.shDirections, "--sh-directions", 1, 4096);
    sh.spacing = whole(a.shSpacing, "--sh-spacing", 1, 8);
    sh.bits = whole(a.shPrecision, "--sh-precision", 8, 16);
    if (a.shVisibility != "global" && a.shVisibility != "local")
        throw InputError("", "--sh-visibility", "'" + a.shVisibility + "' (valid: global, local)");
    sh.global = a.shVisibility == "global";
    sh.progressive = a.shProgressive;
    illumination::validate(sh);
    // The environment is made or read only for a technique that uses it. Its
    // default is each one's natural light (Technique::defaultEnvironment).
    const bool takesEnvironment = !fs.technique->defaultEnvironment().empty();
    const std::string env = a.env.empty() ? std::string(fs.technique->defaultEnvironment()) : a.env;
    if (takesEnvironment && env != "uniform")
        fs.params.environment = env == "sky" ? illumination::sh::proceduralSky() : render::readEnvironment(env);

    const auto bg = sparse::parseNumbers<3>(a.background, "--background", "R,G,B");
    for (double c : bg)
        if (c < 0) throw InputError("", "--background", "'" + a.background + "': a component is negative");
    fs.background = {bg[0], bg[1], bg[2]};

    if (!a.material.empty()) {
        const auto m = sparse::parseNumbers<4>(a.material, "--material", "ka,kd,ks,shininess");
        if (m[0] < 0 || m[1] < 0 || m[2] < 0)
            throw InputError("", "--material", "'" + a.material + "': ka, kd and ks must be >= 0");
        // pow(0, 0) is undefined in GLSL: the specular term needs an exponent > 0.
        if (!(m[3] > 0)) throw InputError("", "--material", "'" + a.material + "': shininess must be > 0");
        fs.material = {m[0], m[1], m[2], m[3]};
    }

    if (a.camera != "perspective" && a.camera != "orthographic")
        throw InputError("", "--camera", "'" + a.camera + "' (valid: perspective, orthographic)");
    p.projection = a.camera == "orthographic" ? render::Projection::Orthographic : render::Projection::Perspective;
    p.fov = sparse::parseNumber(a.fov, "--fov");
    if (!(p.fov > 0 && p.fov < 180)) throw InputError("", "--fov", a.fov + " is outside (0, 180) degrees");
    if (!a.orthoHeight.empty()) {
        p.orthoHeight = sparse::parseNumber(a.orthoHeight, "--ortho-height");
        if (!(*p.orthoHeight > 0 && *p.orthoHeight <= sparse::kMaxWorldCoordinate))
            throw InputError("", "--ortho-height",
                             a.orthoHeight + " must be > 0 and at most 1e18");
    }
    p.zoom = sparse::parseNumber(a.zoom, "--zoom");
    if (!(p.zoom >= kMinZoom && p.zoom <= kMaxZoom)) throw InputError("", "--zoom", a.zoom + " is outside [1e-6, 1e6]");
    if (!a.view.empty()) p.view = parseDirection(a.view, "--view");
    if (!a.eye.empty()) p.eye = parsePosition(a.eye, "--eye");
    if (!a.target.empty()) p.target = parsePosition(a.target, "--target");
    if (!a.up.empty()) p.up = parseDirection(a.up, "--up");

    p.ext = std::filesystem::path(a.output).extension().string();
    if (p.ext != ".png" && p.ext != ".exr") throw InputError(a.output, "-o", "the output must end in .png or .exr");
    if (!a.device.empty()) {
        uint32_t d = 0;
        const auto [end, ec] = std::from_chars(a.device.data(), a.device.data() + a.device.size(), d);
        if (a.device.empty() || ec != std::errc() || end != a.device.data() + a.device.size())
            throw InputError("", "--device", "'" + a.device + "' is neither a device index nor 'list'");
        p.deviceIndex = d;
    }
    if (!a.budget.empty() && !a.deviceMemory.empty())
        throw InputError("", "--budget", "is the old name of --device-memory; give one of them");
    p.deviceMemory = !a.deviceMemory.empty() ? sparse::parseByteSize(a.deviceMemory, "--device-memory")
                     : a.budget.empty()      ? 0
                                             : sparse::parseByteSize(a.budget, "--budget");
    p.memoryLimit = a.memory.empty() ? 0 : sparse::parseByteSize(a.memory, "--memory");
    if (!a.memory.empty() && p.memoryLimit == 0) throw InputError("", "--memory", "must be positive");
    if (a.maxFrames == 0) throw InputError("", "--max-frames", "must be at least 1");
    if (a.repeat < 1) throw InputError("", "--repeat", "must be at least 1");
    if (a.store.empty() && (a.sceneSize < 2 || a.sceneSize > kMaxSceneSize))
        throw InputError("", "--scene-size", std::to_string(a.sceneSize) + " is outside 2.." +
                                                 std::to_string(kMaxSceneSize) + " (larger: svi generate, then render the store)");
    // A budget means the data may not fit: stream it (ray-guided, refining).
    p.stream = a.stream || p.memoryLimit != 0;
    if (a.quality != "fixed" && a.quality != "auto")
        throw InputError("", "--quality", "'" + a.quality + "' (valid: fixed, auto)");
    if (a.quality == "auto") {
        if (a.error.empty() == a.time.empty())
            throw InputError("", a.error.empty() ? "--error" : "--time",
                             "--quality auto needs one target, an error or a time, e.g. --error 0.02 or --time 0.5");
        if (!a.error.empty()) {
            p.autoError = sparse::parseNumber(a.error, "--error");
            if (!(p.autoError > 0 && p.autoError < 1)) throw InputError("", "--error", a.error + " is outside (0, 1)");
        } else {
            p.autoTime = sparse::parseNumber(a.time, "--time");
            if (!(p.autoTime > 0 && std::isfinite(p.autoTime)))
                throw InputError("", "--time", a.time + " is not a positive number of seconds");
        }
        if (!render::hasAutoQuality(*fs.technique))
            throw InputError("", "--quality", "auto is not implemented for " + a.technique);
        // The probes compare whole frames: a streaming pool changes between them.
        if (p.stream) throw InputError("", "--quality", "auto renders resident stores only, not under --memory or --stream");
    } else if (!a.error.empty() || !a.time.empty()) {
        throw InputError("", a.error.empty() ? "--time" : "--error", "is a target of --quality auto");
    }
    if (!a.targetError.empty()) {
        if (a.technique != "path") throw InputError("", "--target-error", "is for --technique path (its noise); others: --quality auto --error");
        if (a.quality == "auto") throw InputError("", "--target-error", "or --quality auto, not both");
        p.targetError = sparse::parseNumber(a.targetError, "--target-error");
        if (!(p.targetError > 0 && p.targetError < 1)) throw InputError("", "--target-error", a.targetError + " is outside (0, 1)");
        const uint32_t batch = fs.params.path.spp;
        p.maxSpp = whole(a.maxSpp, "--max-spp", 1, 1u << 24);
        // --repeat renders the frame again: one batch, not the accumulated mean.
        if (a.repeat > 1) throw InputError("", "--repeat", "is for single frames, not --target-error's batches");
        if (p.maxSpp < render::kMinBatches * batch)
            throw InputError("", "--max-spp", a.maxSpp + " is below " + std::to_string(render::kMinBatches) +
                                                  " batches of --spp " + std::to_string(batch) + " (the error estimate needs them)");
    }
    return p;
}

// The camera of the plan for a volume in the box of `geo`: framed, then
// --zoom, then the explicit --eye, --target, --up and --ortho-height
// (render::placeCamera).
render::Camera placeCamera(const RenderPlan& p, const render::VolumeGeometry& geo) {
    render::CameraPlacement cp;
    cp.projection = p.projection;
    cp.view = p.view;
    cp.fov = p.fov;
    cp.zoom = p.zoom;
    cp.orthoHeight = p.orthoHeight;
    cp.eye = p.eye;
    cp.target = p.target;
    cp.up = p.up;
    return render::placeCamera(cp, geo.boxMin, geo.boxMax);
}

int listDevices() {
    auto r = gpu::Context::listDevices();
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

// Achieved quality: which level the visible regions are rendered from;
// logged, and returned for --stats.
nlohmann::json reportQuality(const streaming::DevicePool& pool, uint32_t level) {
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
    const bool full = !sel.limitedByBudget && (regions == 0 || sel.regionsPerLevel[level] == regions);
    nlohmann::json quality = {{"full_quality", full}, {"limited_by_budget", sel.limitedByBudget},
               {"fraction_of_visible_regions_per_level", frac}, {"bricks_per_level", bricks},
               {"finest_level_requested", level}};
    if (regions)
        std::fprintf(stderr, "svi render: quality: %s%s\n", text.c_str(),
                     sel.limitedByBudget ? " (the budget cannot hold full quality: finer levels did not fit)" : "");
    return quality;
}

// The scene as numbers in the EXR header, for another renderer to set up
// the same one (docs/rendering.md, "The EXR header"): world coordinates of
// the store, directions the light travels, the medium's length unit.
std::map<std::string, std::vector<double>> sceneNumbers(const render::FrameSettings& fs, double deltaRef) {
    auto v3 = [](const glm::dvec3& v) { return std::vector<double>{v.x, v.y, v.z}; };
    const auto& c = fs.camera;
    std::map<std::string, std::vector<double>> n = {
        {"svi:camera:eye", v3(c.eye)},
        {"svi:camera:target", v3(c.target)},
        {"svi:camera:up", v3(c.up)},
        {"svi:camera:orthographic", {c.projection == render::Projection::Orthographic ? 1.0 : 0.0}},
        {"svi:camera:vfovDegrees", {c.vfovDegrees}},
        {"svi:camera:orthoHeight", {c.orthoHeight}},
        {"svi:medium:deltaRef", {deltaRef}},
        {"svi:medium:ambient", v3(fs.ambient)},
        {"svi:medium:ka", {fs.material.ka}},
    };
    const auto lights = render::effectiveLights(fs);
    n["svi:lightCount"] = {double(lights.size())};
    for (size_t i = 0; i < lights.size(); ++i) {
        const std::string k = "svi:light" + std::to_string(i) + ":";
        const bool dir = lights[i].kind == illumination::Light::Kind::Directional;
        n[k + (dir ? "direction" : "position")] = v3(lights[i].vector);
        n[k + "intensity"] = v3(lights[i].color);
    }
    if (fs.technique->name() == "pwi") {
        n["svi:pwi:phaseG"] = {fs.params.phaseG};
        n["svi:pwi:scatter"] = {fs.params.pwi.scatter};
    }
    if (fs.technique->name() == "path") {
        n["svi:path:phaseG"] = {fs.params.phaseG};
        n["svi:path:bounces"] = {double(fs.params.path.bounces)};
    }
    return n;
}

// The image: EXR with the render's attributes, or PNG over the background.
void writeImage(const RenderArgs& a, const render::FrameSettings& fs, const render::FrameResult& r,
                const std::string& tfArg, const std::string& worldFrame, double deltaRef,
                const render::ProgressiveResult* progressive) {
    std::string lightsText;
    for (const auto& l : render::effectiveLights(fs)) lightsText += (lightsText.empty() ? "" : " ") + illumination::describe(l);
    if (std::filesystem::path(a.output).extension() == ".exr") {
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
            {"svi:terminateBelow", fmt(fs.terminateBelow)},
            {"svi:level", std::to_string(r.level)},
            {"svi:background", a.background},
            {"svi:worldFrame", worldFrame},
        };
        // The environment of the techniques that take one: "uniform" (ka La),
        // "sky" or the map's file.
        if (!fs.technique->defaultEnvironment().empty())
            attrs["svi:environment"] = fs.params.environment ? fs.params.environment->name : "uniform";
        if (progressive) {  // the mean in RGBA; its variance as a channel of its own
            attrs["svi:spp"] = std::to_string(progressive->spp);
            attrs["svi:estimatedError"] = fmt(progressive->estimatedError);
        }
        render::writeExr(a.output, r.width, r.height, r.rgba, attrs, progressive ? &progressive->variance : nullptr,
                         sceneNumbers(fs, deltaRef));
    } else {
        render::writePng(a.output, r.width, r.height, r.rgba, fs.background);
    }
    std::fprintf(stderr, "svi render: wrote %s\n", a.output.c_str());
}

// --stats: what the render did, as JSON.
void writeStats(const std::string& path, const RenderArgs& a, const RenderPlan& plan, const render::FrameResult& r,
                const std::vector<double>& frameTimes, double updateSeconds,
                const std::vector<std::pair<std::string, double>>& passSeconds, const std::string& tfArg, const nlohmann::json& quality,
                const sparse::Store& store, const streaming::DevicePool& pool, const streaming::MemoryBudget& ledger,
                const gpu::Context& ctx) {
    const double fastest = *std::min_element(frameTimes.begin(), frameTimes.end());
    nlohmann::json figures = nlohmann::json::object();
    for (const auto& [name, value] : r.cacheFigures) figures[name] = value;
    nlohmann::json passes = nlohmann::json::object();
    for (const auto& [name, seconds] : passSeconds) passes[name] = seconds;
    nlohmann::json j = {
        {"device", r.device},
        {"image", {{"width", r.width}, {"height", r.height}}},
        {"technique", r.technique},
        {"frame_seconds", r.frameSeconds},
        {"pool_build_seconds", r.uploadSeconds},
        {"samples_taken", r.samplesTotal},
        {"passes", r.passes},
        {"samples_per_second", r.samplesTotal / std::max(r.frameSeconds, 1e-9)},
        {"frame_seconds_all", frameTimes},
        {"frame_seconds_min", fastest},
        {"samples_per_second_max", r.samplesTotal / std::max(fastest, 1e-9)},
        {"bricks_resident", r.bricksResident},
        {"cache",
         {{"update_seconds", updateSeconds}, {"pass_seconds", passes}, {"bytes", r.cacheBytes}, {"bricks", r.cacheBricks},
          {"figures", figures}}},
        {"bytes_on_device", r.deviceBytes},
        {"level", r.level},
        {"camera", plan.fs.camera.describe()},
        {"transfer_function", tfArg},
        {"store", a.store},
        {"world_frame", store.info().worldFrame},
    };
    const auto rc = store.cacheStats();
    const auto hc = pool.hostCache().stats();
    const auto& tot = pool.totals();
    nlohmann::json owners = nlohmann::json::object();
    for (const auto& [name, bytes] : ledger.peakByOwner()) owners[name] = bytes;
    j["streaming"] = plan.stream;
    j["frames"] = r.frames;
    j["converged"] = r.converged;
    j["first_frame_seconds"] = r.firstFrameSeconds;
    j["total_seconds"] = r.totalSeconds;
    j["memory"] = {{"limit_bytes", plan.memoryLimit},
                   {"device_memory_bytes", plan.deviceMemory},
                   {"device_counts_as_host", pool.deviceIsHostMemory()},
                   {"peak_accounted_bytes", ledger.peak()},
                   {"peak_accounted_by_owner", owners},
                   {"peak_rss_bytes", peakResidentBytes()}};
    if (!pool.deviceIsHostMemory()) {
        nlohmann::json device = nlohmann::json::object();
        for (const auto& [name, bytes] : pool.deviceMemory().peakByOwner()) device[name] = bytes;
        j["memory"]["device_peak_accounted_by_owner"] = device;
    }
    // What was really allocated, to check against the ledger's owners: every
    // vkAllocateMemory, and the store reader's own count of what it held.
    const auto alloc = ctx.allocated();
    nlohmann::json allocOwners = nlohmann::json::object();
    for (const auto& [name, a] : ctx.allocatedByOwner()) allocOwners[name] = a.peakBytes;
    j["memory"]["allocated"] = {{"device_peak_bytes", alloc.peakBytes},
                                {"device_allocations", alloc.allocations},
                                {"device_peak_by_owner", allocOwners},
                                {"store_reader_cache_peak_bytes", rc.peakBytes}};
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
    std::ofstream os(path);
    if (!os) throw IoError("cannot write " + path);
    os << j.dump(2) << "\n";
}

// The store to render: the given one, or the default scene converted into a
// temporary store, removed (and its lock released) when this goes.
class StoreToRender {
public:
    explicit StoreToRender(const RenderArgs& a) : path_(a.store) {
        if (!path_.empty()) return;
        // Named like a partial file (sparse/atomic_file.h) and held locked
        // while the render runs: one killed before it removes the store
        // leaves a file that the next svi writing in that folder removes.
        temp_ = std::filesystem::temp_directory_path() / (".svi-default-scene.vdb.partial-" + std::to_string(::getpid()));
        auto src = sparse::makeScene(a.scene, a.sceneSize);
        removeOnInterrupt(temp_.string());
        sparse::writeStore(*src, temp_.string());
        lock_ = ::open(temp_.c_str(), O_RDONLY | O_CLOEXEC);
        if (lock_ >= 0) ::flock(lock_, LOCK_EX);
        path_ = temp_.string();
        std::fprintf(stderr, "svi render: no store given, rendering the built-in scene '%s' (%llu^3)\n", a.scene.c_str(),
                     (unsigned long long)a.sceneSize);
    }
    ~StoreToRender() {
        if (!temp_.empty()) std::filesystem::remove(temp_);
        if (lock_ >= 0) ::close(lock_);
    }
    StoreToRender(const StoreToRender&) = delete;
    StoreToRender& operator=(const StoreToRender&) = delete;
    const std::string& path() const { return path_; }

private:
    std::string path_;
    std::filesystem::path temp_;
    int lock_ = -1;
};

// What the render job gives the reports: the final frame and how it came.
struct RenderJob {
    render::FrameResult frame;
    double updateSeconds = 0;  // the technique's cache updates, all frames
    std::vector<std::pair<std::string, double>> passSeconds;  // of those, each update pass's, all frames
    std::optional<render::QualityFit> autoFit;
    render::QualityChoice autoChoice;
    std::optional<render::ProgressiveResult> progressive;
    double firstFrameRmse = -1, firstFrameRatio = 1;  // streamed --target-error: the first frame against the mean
};

// Frame f's cache update, added to the job's: in all, and by pass.
void addUpdate(RenderJob& job, const render::FrameResult& f) {
    job.updateSeconds += f.updateSeconds;
    for (const auto& [pass, seconds] : f.cachePassSeconds) {
        auto it = std::find_if(job.passSeconds.begin(), job.passSeconds.end(), [&](const auto& p) { return p.first == pass; });
        if (it == job.passSeconds.end()) job.passSeconds.push_back({pass, seconds});
        else it->second += seconds;
    }
}

// --quality auto, then the frames: streamed until converged (resident, the
// first frame is final), then path's batches to --target-error.
RenderJob runJob(const RenderArgs& a, RenderPlan& plan, render::Renderer& renderer, illumination::CacheFile* cacheFile) {
    render::FrameSettings& fs = plan.fs;
    const bool stream = plan.stream;
    RenderJob job;
    render::FrameResult& r = job.frame;
    if (plan.autoError > 0 || plan.autoTime > 0) {
        job.autoFit = render::measureQuality(renderer, fs);
        job.autoChoice = plan.autoError > 0 ? render::chooseQuality(*job.autoFit, plan.autoError)
                                            : render::chooseQualityForTime(*job.autoFit, plan.autoTime);
        render::applyQuality(fs, job.autoChoice);
        std::fprintf(stderr, "svi render: quality auto for %s %g%s: %s (%s; probes took %.2f s)\n",
                     plan.autoError > 0 ? "error" : "time", plan.autoError > 0 ? plan.autoError : plan.autoTime,
                     plan.autoError > 0 ? "" : " s", job.autoChoice.label().c_str(), job.autoChoice.reason.c_str(),
                     job.autoFit->probeSeconds);
    }
    // The cache file takes the chosen setting's caches, not the probes'.
    renderer.setCacheFile(cacheFile);
    // Streaming refines over frames until the rays find every brick they
    // enter at its selected level; resident, the first frame is final
    // (with --target-error, the batches below are the frames), unless lao's or sh's
    // progressive cache refines it over the frames after.
    std::vector<float> firstFrame;  // streamed --target-error: the image on the first pool, for its bias
    const uint32_t maxFrames = stream ? a.maxFrames : fs.technique->refinementFrames(fs.params);
    if (stream || plan.targetError == 0) r = renderer.renderConverged(fs, maxFrames, [&](const render::FrameResult& f) {
        addUpdate(job, f);
        if (f.cacheRefining)
            std::fprintf(stderr, "svi render: frame %u: %.3f s on a first cache from fewer directions "
                         "(updated in %.3f s); refining\n", f.frames, f.frameSeconds, f.updateSeconds);
        if (stream && plan.targetError > 0 && firstFrame.empty()) firstFrame = f.rgba;
        if (stream)
            std::fprintf(stderr, "svi render: frame %u: %.3f s, %llu bricks entered, %llu at their level, %llu loaded, %llu evicted\n",
                         f.frames, f.frameSeconds, (unsigned long long)f.feedback.touched,
                         (unsigned long long)f.feedback.satisfied, (unsigned long long)f.feedback.loaded,
                         (unsigned long long)f.feedback.evicted);
    });
    if (plan.targetError == 0) return job;
    // A progress line: rewritten in place on a terminal, else at every
    // power-of-two batch count (and the last).
    const bool tty = ::isatty(STDERR_FILENO);
    auto line = [&](const render::ProgressiveResult& p, bool last) {
        if (!tty && !last && (p.batches & (p.batches - 1)) != 0) return;
        std::fprintf(stderr, "%ssvi render: path: %u spp, estimated error %.3g (target %g), %.1f s%s", tty ? "\r" : "",
                     p.spp, p.estimatedError, plan.targetError, p.frame.frameSeconds, tty && !last ? "" : "\n");
    };
    job.progressive = render::renderProgressive(renderer, fs, plan.targetError, plan.maxSpp,
                                                [&](const render::ProgressiveResult& p) { line(p, false); });
    const auto& progressive = *job.progressive;
    line(progressive, true);
    if (!progressive.reached)
        std::fprintf(stderr, "svi render: stopped at --max-spp %u with the estimated error %.3g above the target %g\n",
                     plan.maxSpp, progressive.estimatedError, plan.targetError);
    if (!firstFrame.empty() && firstFrame.size() == progressive.frame.rgba.size()) {
        // The batches ran on the converged pool; the first frame, on the
        // ancestors resident before the rays asked for more, shows the bias
        // streaming would have left (its noise included).
        double sumFirst = 0, sumMean = 0;
        for (size_t i = 0; i < firstFrame.size(); ++i)
            if (i % 4 != 3) sumFirst += firstFrame[i], sumMean += progressive.frame.rgba[i];
        job.firstFrameRmse = render::relativeRmse(firstFrame, progressive.frame.rgba);
        job.firstFrameRatio = sumMean > 0 ? sumFirst / sumMean : 1;
        std::fprintf(stderr, "svi render: path: the first frame, on the pool before streaming, against the mean: "
                     "relative RMSE %.3g (one batch's noise included), sum ratio %.4f\n",
                     job.firstFrameRmse, job.firstFrameRatio);
    }
    const uint32_t frames = r.frames;
    addUpdate(job, progressive.frame);
    r = progressive.frame;
    r.frames = stream ? frames : 1;
    return job;
}

// The --stats "quality" block: the pool's level of detail, path's batches,
// and what --quality auto chose, predicted and reached.
nlohmann::json qualityReport(const streaming::DevicePool& pool, uint32_t level, const RenderPlan& plan, const RenderJob& job) {
    nlohmann::json quality = reportQuality(pool, level);
    const render::FrameResult& r = job.frame;
    if (job.progressive) {
        const auto& pr = *job.progressive;
        quality["progressive"] = {{"target_error", plan.targetError}, {"estimated_error", pr.estimatedError},
                                  {"reached", pr.reached}, {"spp", pr.spp},
                                  {"batches", pr.batches}, {"max_spp", plan.maxSpp}};
        if (job.firstFrameRmse >= 0) {
            quality["progressive"]["first_frame_relative_rmse"] = job.firstFrameRmse;
            quality["progressive"]["first_frame_sum_ratio"] = job.firstFrameRatio;
        }
    }
    if (job.autoFit) {
        const auto& fit = *job.autoFit;
        const auto& choice = job.autoChoice;
        // path renders no reference: its probes measured its noise.
        const bool measured = !fit.reference.empty();
        const double reached = measured ? render::relativeRmse(r.rgba, fit.reference) : 0;
        const double took = r.frameSeconds + job.updateSeconds;
        if (measured)
            std::fprintf(stderr, "svi render: quality auto: reached error %.3g in %.3g s against %s (predicted %.3g in %.3g s)\n",
                         reached, took, fit.technique.c_str(), choice.predictedError, choice.predictedSeconds);
        else
            std::fprintf(stderr, "svi render: quality auto: %.3g s (predicted %.3g s); the error, predicted %.3g, is not "
                                 "measured: %s has no reference render (its probes measured its noise from two seeds)\n",
                         took, choice.predictedSeconds, choice.predictedError, fit.technique.c_str());
        nlohmann::json knobs = nlohmann::json::array();
        for (const auto& k : fit.knobs) {
            nlohmann::json probes = nlohmann::json::array();
            for (const auto& p : k.probes) probes.push_back({{"value", p.value}, {"error", p.error}, {"seconds", p.seconds}});
            knobs.push_back({{"parameter", k.parameter}, {"reference_value", k.referenceValue}, {"probes", probes}});
        }
        nlohmann::json chosen = nlohmann::json::object();
        for (const auto& [p, v] : choice.settings) chosen[p] = v;
        quality["auto"] = {{"target_error", plan.autoError > 0 ? nlohmann::json(plan.autoError) : nlohmann::json(nullptr)},
                           {"target_seconds", plan.autoTime > 0 ? nlohmann::json(plan.autoTime) : nlohmann::json(nullptr)},
                           {"chosen", chosen}, {"predicted_error", choice.predictedError},
                           {"predicted_seconds", choice.predictedSeconds}, {"reached_error", measured ? nlohmann::json(reached) : nlohmann::json(nullptr)},
                           {"reached_seconds", took}, {"knobs", knobs}, {"reference_seconds", fit.referenceSeconds},
                           {"probe_seconds", fit.probeSeconds}, {"reason", choice.reason}};
    }
    return quality;
}

int runRender(const RenderArgs& a) {
    if (a.device == "list") return listDevices();

    // Every option is checked before any file is read or written.
    RenderPlan plan = planRender(a);
    render::FrameSettings& fs = plan.fs;

    const StoreToRender storeFile(a);
    auto store = sparse::Store::open(storeFile.path());
    const auto& info = store->info();
    std::string tfArg = a.tf.empty() ? (a.store.empty() ? "phantom" : "grayscale") : a.tf;
    auto tf = render::TransferFunction::fromArgument(tfArg, info.valueRange);
    if (a.level >= info.levels.size())
        throw InputError(a.store, "--level", std::to_string(a.level) + " but the store has levels 0.." +
                                                 std::to_string(info.levels.size() - 1));
    fs.camera = placeCamera(plan, render::geometryOf(info));
    // A damaged cache file is refused here, before anything is written.
    std::unique_ptr<illumination::CacheFile> cacheFile;
    if (!plan.cacheFile.empty()) cacheFile = std::make_unique<illumination::CacheFile>(plan.cacheFile);

    gpu::ContextOptions co;
    co.deviceIndex = plan.deviceIndex;
    auto ctxResult = gpu::Context::create(co);
    if (!ctxResult) {
        const auto& e = ctxResult.error();
        if (plan.deviceIndex && !e.noDevice && e.result == VK_SUCCESS) throw InputError("", "--device", e.text());
        std::fprintf(stderr, "svi: %s%s\n", e.noDevice ? "no Vulkan device: " : "Vulkan set-up failed: ", e.text().c_str());
        return kFailure;
    }
    auto& ctx = *ctxResult.value();
    std::fprintf(stderr, "svi render: device %s\n", ctx.deviceDescription().c_str());
    for (const auto& d : ctx.reports())
        if (d.index != ctx.chosen().index) std::fprintf(stderr, "svi render:   not used %s: %s\n", d.describe().c_str(), d.reason.c_str());

    // The ledger: everything the caches, the pool and the frame hold.
    streaming::MemoryBudget ledger(plan.memoryLimit);
    render::Renderer renderer(ctx);
    streaming::PoolOptions po;
    po.level = a.level;
    po.budgetBytes = plan.deviceMemory;
    po.memory = &ledger;
    po.stream = plan.stream;
    po.maxLoadsPerFrame = a.maxLoadsPerFrame;
    // The frame buffers, the transfer-function table and the pass
    // parameters come after the pool: hold their bytes back.
    po.reserveBytes = render::frameReserveBytes(fs.width, fs.height);
    po.cacheBytesPerVoxel = fs.technique->cacheBytesPerVoxel(fs.params, info.brickSize);
    po.reserveBytes += fs.technique->cacheFixedBytes(fs.params, info, po.stream);
    po.lodTolerance = fs.lodTolerance;  // resident: the pool holds the cut for this view
    po.lodView = render::lodViewOf(fs);
    po.log = [](const std::string& m) { std::fprintf(stderr, "svi render: %s\n", m.c_str()); };
    RenderJob job;
    try {
        renderer.setVolume(*store, tf, po);
        job = runJob(a, plan, renderer, cacheFile.get());
    } catch (const streaming::BudgetError& e) {
        throw InputError("", a.memory.empty() ? "--device-memory" : "--memory", e.what());
    }
    render::FrameResult& r = job.frame;
    auto& pool = renderer.pool();
    for (const auto& c : pool.corruptReports()) std::fprintf(stderr, "svi render: corrupt brick treated as missing: %s\n", c.c_str());
    if (plan.stream)
        std::fprintf(stderr, "svi render: %s after %u frames; peak accounted %s of %s\n",
                     r.converged ? "converged" : "not converged", r.frames, sparse::formatBytes(ledger.peak()).c_str(),
                     plan.memoryLimit ? sparse::formatBytes(plan.memoryLimit).c_str() : "unlimited");
    const nlohmann::json quality = qualityReport(pool, a.level, plan, job);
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
        auto tw0 = std::chrono::steady_clock::now();
        r = renderer.render(fs);
        std::fprintf(stderr, "TMPWALL %.4f frame %.4f\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - tw0).count(), r.frameSeconds);
        frameTimes.push_back(r.frameSeconds);
        addUpdate(job, r);
    }

    std::fprintf(stderr,
                 "svi render: %ux%u %s, level %u, %llu bricks resident, %s on the device, frame %.3f s, "
                 "%llu samples (%.1f M/s), pool build %.3f s\n",
                 r.width, r.height, r.technique.c_str(), r.level, (unsigned long long)r.bricksResident,
                 sparse::formatBytes(r.deviceBytes).c_str(), r.frameSeconds, (unsigned long long)r.samplesTotal,
                 r.samplesTotal / std::max(r.frameSeconds, 1e-9) / 1e6, r.uploadSeconds);
    if (r.cacheBytes) {
        std::string passes;
        for (const auto& [name, seconds] : job.passSeconds) {
            char p[96];
            std::snprintf(p, sizeof p, "%s%s %.3f s", passes.empty() ? " (" : ", ", name.c_str(), seconds);
            passes += p;
        }
        if (!passes.empty()) passes += ")";
        std::fprintf(stderr, "svi render: %s cache: %llu bricks, %s, updated in %.3f s%s\n", r.technique.c_str(),
                     (unsigned long long)r.cacheBricks, sparse::formatBytes(r.cacheBytes).c_str(), job.updateSeconds,
                     passes.c_str());
    }
    for (const auto& [name, value] : r.cacheFigures)
        std::fprintf(stderr, "svi render: %s cache: %s %.4g\n", r.technique.c_str(), name.c_str(), value);

    writeImage(a, fs, r, tfArg, info.worldFrame, render::geometryOf(info).deltaRef,
               job.progressive ? &*job.progressive : nullptr);
    if (cacheFile) {
        const uint64_t added = cacheFile->added();
        cacheFile->commit();
        std::fprintf(stderr, "svi render: cache file %s: %llu bricks written%s\n", cacheFile->path().c_str(),
                     (unsigned long long)added, added ? "" : " (it holds what this render needed)");
    }

    if (!a.stats.empty())
        writeStats(a.stats, a, plan, r, frameTimes, job.updateSeconds, job.passSeconds, tfArg, quality, *store, pool, ledger,
                   ctx);
    auto messages = ctx.validationMessages();
    for (const auto& m : messages) std::fprintf(stderr, "svi render: validation %s\n", m.c_str());
    if (!messages.empty() && ctx.validation().failOnMessage) {
        std::fprintf(stderr, "svi render: %zu validation message(s) and SVI_VALIDATION has fail: exit 1\n", messages.size());
        return kFailure;
    }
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
    }() + "), medium:SIGMA_A,SIGMA_S (extinction linear in the value) or a .json file (docs/transfer-function.md); "
                "default phantom for the built-in scene, else grayscale");
    c->add_option("--technique", args->technique, "illumination technique: " + illumination::techniqueNames())
        ->capture_default_str();
    c->add_option("--light", args->lights, "dir:X,Y,Z (direction light travels) or point:X,Y,Z, or area lights (sh, path) cone:X,Y,Z:DEGREES and sphere:X,Y,Z:RADIUS; then [:INTENSITY]; repeatable");
    c->add_option("--size", args->size, "image size WxH, 1 to 16384 pixels per side")->capture_default_str();
    c->add_option("--camera", args->camera, "perspective or orthographic")->capture_default_str();
    c->add_option("--eye", args->eye, "eye position X,Y,Z (world); default frames the volume");
    c->add_option("--target", args->target, "look-at point X,Y,Z; default the volume centre");
    c->add_option("--up", args->up, "up vector X,Y,Z; default 0,1,0");
    c->add_option("--view", args->view, "direction X,Y,Z from the volume centre towards the default eye (framing kept); "
                                        "default 0.55,0.4,1");
    c->add_option("--zoom", args->zoom, "move the framed eye closer (> 1) or farther (< 1); 1e-6 to 1e6")->capture_default_str();
    c->add_option("--repeat", args->repeat, "render the frame N times; --stats lists every frame time and the fastest")
        ->capture_default_str();
    c->add_option("--fov", args->fov, "vertical field of view in degrees (perspective), strictly between 0 and 180")->capture_default_str();
    c->add_option("--ortho-height", args->orthoHeight, "image height in world units (orthographic), > 0");
    c->add_option("--quality", args->quality,
                  "fixed (the options as given) or auto: the technique chooses its speed-for-accuracy options (step, pwi "
                  "step, AO directions, step and cache spacing, SH spacing, bands and directions, spp, level of detail) for --error or "
                  "--time, from probe renders against its finest setting (docs/bench.md)")
        ->capture_default_str();
    c->add_option("--error", args->error, "--quality auto's target: relative RMSE in (0, 1), e.g. 0.02 (the fastest setting predicted to reach it)");
    c->add_option("--time", args->time, "--quality auto's target: seconds for the cache update and the frame, e.g. 0.5 "
                                        "(the most accurate setting predicted to fit)");
    c->add_option("--step", args->step, "ray step in units of the smallest voxel spacing, 1/64 (0.015625) to 1e6")->capture_default_str();
    c->add_option("--terminate-below", args->terminateBelow,
                  "a ray stops once its transmittance is below T, in [0, 1) (0: never); leaves out at most T of a "
                  "pixel (ray-cast techniques; path ignores it)")
        ->capture_default_str();
    c->add_option("--level", args->level, "finest store level to render")->capture_default_str();
    c->add_option("--lod-tolerance", args->lodTolerance,
                  "level of detail per region: the fraction, in [0, 1], of the transfer function's distortion (from the "
                  "store's per-brick histograms and the screen footprints) the selected bricks may leave unrefined; "
                  "0: every visible brick at --level (docs/streaming.md)")
        ->capture_default_str();
    c->add_option("--memory", args->memory,
                  "memory budget (e.g. 512M) for caches, brick pool and frame; on a CPU device (lavapipe) device "
                  "memory counts too. Streams: refines over frames; coarser levels when the bricks do not fit");
    c->add_option("--device-memory", args->deviceMemory, "bytes for the device brick atlas at most (e.g. 256M)");
    c->add_option("--budget", args->budget, "old name of --device-memory");
    c->add_flag("--stream", args->stream, "stream bricks as rays request them (implied by --memory)");
    c->add_option("--max-frames", args->maxFrames, "streaming: frames rendered at most while refining")->capture_default_str();
    c->add_option("--max-loads", args->maxLoadsPerFrame, "streaming: bricks loaded between two frames at most (0: all requested)")
        ->capture_default_str();
    c->add_option("--cache", args->cache,
                  "lao, pwi, sh: keep the caches between runs: off, on (STEM.svicache beside the store) or a cache file; "
                  "reused while store, transfer function, light and parameters are unchanged")
        ->capture_default_str();
    c->add_option("--dump-cache", args->dumpCache, "write the brick pool, page table, host cache and ledger state as JSON");
    c->add_option("--background", args->background, "background colour R,G,B (linear) for PNG output")->capture_default_str();
    c->add_option("--material", args->material, "phong: ka,kd,ks,shininess (default 0.25,0.75,0.35,32)");
    c->add_option("--phong-gradient", args->phongGradient,
                  "phong: where the opacity gradient is taken: sample (central differences at every sample) or voxel "
                  "(at the voxel centres, cached per brick, interpolated: faster)")
        ->capture_default_str();
    c->add_option("--ao-radius", args->aoRadius, "lao: neighbourhood radius R in units of the smallest voxel spacing")->capture_default_str();
    c->add_option("--ao-offset", args->aoOffset, "lao: start offset a of each ray (self-occlusion), same units, < R")->capture_default_str();
    c->add_option("--ao-step", args->aoStep, "lao: step along each ray, same units, 1/64 to 1e4")->capture_default_str();
    c->add_option("--ao-directions", args->aoDirections, "lao: rays per voxel, 1 to 4096")->capture_default_str();
    c->add_option("--ao-spacing", args->aoSpacing, "lao: cache texel spacing in voxels of the brick's level: 1, 2, 4 or 8")->capture_default_str();
    c->add_option("--ao-far", args->aoFar,
                  "lao: distance D (same units, in (a, R); 0 none) beyond which the rays sample the coarser store level "
                  "--ao-far-level L, in steps 2^L times longer")
        ->capture_default_str();
    c->add_option("--ao-far-level", args->aoFarLevel, "lao: the store level sampled beyond --ao-far, 1 to 15")
        ->capture_default_str();
    c->add_option("--pwi-segment", args->pwiSegment, "pwi: segment length L in units of the smallest voxel spacing, at most the brick size")->capture_default_str();
    c->add_option("--pwi-step", args->pwiStep, "pwi: step along each segment, same units")->capture_default_str();
    c->add_option("--pwi-scatter", args->pwiScatter,
                  "pwi: weight W of the first-order in-scattering, the shadow ray's emission, in [0, 1000]; 0 none")
        ->capture_default_str();
    c->add_option("--ao-form", args->aoForm, "lao: volumetric (light all along each ray) or dirac (at radius R only)")->capture_default_str();
    c->add_flag("--ao-progressive", args->aoProgressive,
                "lao: a new cache first from a quarter of the directions or fewer, then 4x as many in each frame up to all of them");
    c->add_option("--spp", args->spp, "path: samples per pixel (with --target-error: per batch)")->capture_default_str();
    c->add_option("--target-error", args->targetError,
                  "path: batches of --spp samples, each its own seed, until the relative error estimated from their "
                  "spread is at most this, in (0, 1); the EXR gets a variance channel");
    c->add_option("--max-spp", args->maxSpp, "path --target-error: samples per pixel at most")->capture_default_str();
    c->add_option("--bounces", args->bounces, "path: scattering events per path at most, 0 to 1024")->capture_default_str();
    c->add_option("--seed", args->seed, "path: seed of the random numbers (the same seed, the same image)")->capture_default_str();
    c->add_option("--sh-bands", args->shBands, "sh: SH bands, 2 to 4 (4, 9 or 16 coefficients)")->capture_default_str();
    c->add_option("--sh-radius", args->shRadius, "sh: local neighbourhood radius in units of delta_ref, at most the brick size")->capture_default_str();
    c->add_option("--sh-step", args->shStep, "sh: step of the visibility rays, same units")->capture_default_str();
    c->add_option("--sh-directions", args->shDirections, "sh: visibility rays per cache texel, 1 to 4096")->capture_default_str();
    c->add_option("--sh-spacing", args->shSpacing, "sh: cache texel spacing in voxels of the brick's level: 1, 2, 4 or 8")->capture_default_str();
    c->add_option("--sh-precision", args->shPrecision, "sh: bits per stored coefficient, 8 or 16")->capture_default_str();
    c->add_flag("--sh-progressive", args->shProgressive,
                "sh: a new cache first from a quarter of the directions or fewer, then 4x as many in each frame up to all of them");
    c->add_option("--sh-visibility", args->shVisibility, "sh: global (to the volume's boundary) or local (to the radius)")->capture_default_str();
    c->add_option("--env", args->env,
                  "sh, path: environment light: sky (procedural), uniform (ka La, the others' ambient light) or a "
                  "lat-long EXR, +y up; default sky for sh, uniform for path");
    c->add_option("--phase-g", args->phaseG,
                  "path and pwi: Henyey-Greenstein phase parameter g in (-0.99, 0.99); 0 isotropic")
        ->capture_default_str();
    c->add_option("--device", args->device, "device index, or 'list' to list the devices");
    c->add_option("--stats", args->stats, "write what the render did as JSON");
    c->add_option("--scene", args->scene, "built-in scene when no STORE is given")->capture_default_str();
    c->add_option("--scene-size", args->sceneSize, "voxels per side of the built-in scene")->capture_default_str();
    commands.push_back({c, [args] { return runRender(*args); }});
}

}  // namespace svi::cli
