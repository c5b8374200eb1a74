// svi render [STORE] -o out.png|out.exr: ray-casts a store (or, without one,
// the built-in default scene) on a Vulkan device. docs/rendering.md is the manual.
#include <unistd.h>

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

namespace svi::cli {

namespace {

struct RenderArgs {
    std::string store, output = "svi-render.png", tf, technique = "phong", size = "512x512";
    std::vector<std::string> lights;
    std::string camera = "perspective", eye, target, up, background = "0,0,0", material, device, stats, budget;
    std::string scene = sparse::kDefaultScene;
    uint64_t sceneSize = 128;
    double fov = 30, orthoHeight = 0, step = 0.5;
    uint32_t level = 0;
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
    uint64_t budget = a.budget.empty() ? 0 : sparse::parseByteSize(a.budget, "--budget");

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
    fs.camera = render::frameBox(geo.boxMin, geo.boxMax, proj, {0.55, 0.4, 1.0}, a.fov);
    if (!a.eye.empty()) fs.camera.eye = parseVec3(a.eye, "--eye");
    if (!a.target.empty()) fs.camera.target = parseVec3(a.target, "--target");
    if (!a.up.empty()) fs.camera.up = parseVec3(a.up, "--up");
    if (a.orthoHeight > 0) fs.camera.orthoHeight = a.orthoHeight;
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

    render::Renderer renderer(ctx);
    render::PoolOptions po;
    po.level = a.level;
    po.budgetBytes = budget;
    po.log = [](const std::string& m) { std::fprintf(stderr, "svi render: %s\n", m.c_str()); };
    renderer.setVolume(*store, tf, po);
    render::FrameResult r = renderer.render(fs);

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
            {"bricks_resident", r.bricksResident},
            {"bytes_on_device", r.deviceBytes},
            {"level", r.level},
            {"camera", fs.camera.describe()},
            {"transfer_function", tfArg},
            {"store", a.store},
        };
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
    c->add_option("--fov", args->fov, "vertical field of view in degrees (perspective)")->capture_default_str();
    c->add_option("--ortho-height", args->orthoHeight, "image height in world units (orthographic)");
    c->add_option("--step", args->step, "ray step in units of the smallest voxel spacing")->capture_default_str();
    c->add_option("--level", args->level, "finest store level to render")->capture_default_str();
    c->add_option("--budget", args->budget, "device bytes for the brick atlas (e.g. 512M); coarser levels when exceeded");
    c->add_option("--background", args->background, "background colour R,G,B (linear) for PNG output")->capture_default_str();
    c->add_option("--material", args->material, "phong: ka,kd,ks,shininess (default 0.25,0.75,0.35,32)");
    c->add_option("--device", args->device, "device index, or 'list' to list the devices");
    c->add_option("--stats", args->stats, "write what the render did as JSON");
    c->add_option("--scene", args->scene, "built-in scene when no STORE is given")->capture_default_str();
    c->add_option("--scene-size", args->sceneSize, "voxels per side of the built-in scene")->capture_default_str();
    commands.push_back({c, [args] { return runRender(*args); }});
}

}  // namespace svi::cli
