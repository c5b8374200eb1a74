// svi bench: speed against accuracy. For each scene, every technique is run
// over the parameters that trade one for the other, timed, and measured
// against two references: the converged path tracer for the lit model, and
// the technique's own most exact setting for its own approximation. Writes
// one JSON of all runs and a chart per scene and reference (docs/bench.md).
#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <thread>

#include "cli_common.h"
#include "gpu/context.h"
#include "illumination/technique.h"
#include "render/camera.h"
#include "render/chart.h"
#include "render/image_compare.h"
#include "render/image_io.h"
#include "render/quality.h"
#include "render/renderer.h"
#include "sparse/errors.h"
#include "sparse/importers.h"
#include "sparse/number_list.h"
#include "sparse/scenes.h"
#include "sparse/store.h"
#include "streaming/memory_budget.h"

namespace svi::cli {

extern const char* const kBuildCommit;  // build_info.cpp, generated

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// The light every lit technique gets: pwi's default direction (from above
// the front right, so that shadows show) and the ambient ka*La of the
// default material, which path and sh treat as a uniform environment.
constexpr const char* kLight = "dir:-0.5,-1,-0.7";

struct SceneSpec {
    std::string name;
    std::string generated;  // a built-in scene, or
    std::string dataFile;   // a file under --data
    std::string tf;
    glm::dvec3 view = render::kDefaultViewDirection;
    std::optional<glm::dvec3> up;
};

const std::vector<SceneSpec>& sceneSpecs() {
    static const std::vector<SceneSpec> s = {
        {"phantom", "phantom", "", "phantom", render::kDefaultViewDirection, std::nullopt},
        {"cloud", "cloud", "", "cloud", render::kDefaultViewDirection, std::nullopt},
        {"thin", "thin", "", "ct-bone", render::kDefaultViewDirection, std::nullopt},
        {"engine", "", "opensci/engine.nii.gz", "ct-bone", render::kDefaultViewDirection, std::nullopt},
        {"vtkjs_lidc2", "", "vtkjs_lidc2/LIDC2.nhdr", "ct-soft", {0.45, -1, 0.35}, glm::dvec3(0, 0, 1)},
        {"colin27", "", "colin27/ch2.nii.gz", "mri-skin", {0.8, 1, -0.25}, glm::dvec3(0, 0, 1)},
        {"smoke", "", "openvdb_samples/smoke.vdb", "cloud", render::kDefaultViewDirection, std::nullopt},
    };
    return s;
}

// One point of a technique's sweep: its parameters (as JSON for the
// record), the store level, and what they change in the frame settings.
struct Setting {
    std::string label;
    json params;
    uint32_t level = 0;
    std::function<void(render::FrameSettings&)> apply;
};

struct Sweep {
    std::string technique;
    std::vector<Setting> settings;
    std::optional<Setting> own;  // the technique's own reference (path: the lit reference itself)
};

// " level L" for settings above the run's finest level.
std::string levelSuffix(uint32_t level) { return level ? " level " + std::to_string(level) : ""; }

Setting stepSetting(double step, uint32_t level = 0) {
    char label[64];
    std::snprintf(label, sizeof label, "step %g%s", step, levelSuffix(level).c_str());
    return {label, {{"step", step}}, level, [step](render::FrameSettings& fs) { fs.stepVoxels = step; }};
}

// phong with its gradient from the voxels (--phong-gradient voxel): another
// model, so its distance to phong's own reference (the gradient at every
// sample) keeps the model's part.
Setting voxelGradientSetting(double step) {
    Setting s = stepSetting(step);
    s.label += ", voxel gradients";
    s.params["phong_gradient"] = "voxel";
    s.apply = [step](render::FrameSettings& fs) {
        fs.stepVoxels = step;
        fs.params.phong.voxelGradient = true;
    };
    return s;
}

Setting laoSetting(uint32_t directions, double aoStep, uint32_t level = 0, uint32_t spacing = 1) {
    char label[64];
    std::snprintf(label, sizeof label, "%u dirs, ao step %g%s%s", directions, aoStep,
                  spacing > 1 ? (", spacing " + std::to_string(spacing)).c_str() : "", levelSuffix(level).c_str());
    return {label, {{"ao_directions", directions}, {"ao_step", aoStep}, {"ao_spacing", spacing}}, level,
            [=](render::FrameSettings& fs) {
                fs.params.ao.directions = directions;
                fs.params.ao.step = aoStep;
                fs.params.ao.spacing = spacing;
            }};
}

Setting pwiSetting(double step, double segment, uint32_t level = 0) {
    char label[64];
    std::snprintf(label, sizeof label, "pwi step %g, L %g%s", step, segment, levelSuffix(level).c_str());
    return {label, {{"pwi_step", step}, {"pwi_segment", segment}}, level, [=](render::FrameSettings& fs) {
                fs.params.pwi.step = step;
                fs.params.pwi.segment = segment;
            }};
}

Setting shSetting(uint32_t bands, uint32_t spacing, uint32_t directions, uint32_t level = 0) {
    char label[64];
    std::snprintf(label, sizeof label, "%u bands, spacing %u, %u dirs%s", bands, spacing, directions, levelSuffix(level).c_str());
    return {label, {{"sh_bands", bands}, {"sh_spacing", spacing}, {"sh_directions", directions}}, level,
            [=](render::FrameSettings& fs) {
                fs.params.sh.bands = bands;
                fs.params.sh.spacing = spacing;
                fs.params.sh.directions = directions;
            }};
}

Setting pathSetting(uint32_t spp, uint32_t seed) {
    return {std::to_string(spp) + " spp", {{"spp", spp}, {"seed", seed}}, 0, [=](render::FrameSettings& fs) {
                fs.params.path.spp = spp;
                fs.params.path.seed = seed;
            }};
}

// The sweeps: each technique's speed-for-accuracy parameters, cheapest
// first. --quick keeps the ones that move the error most.
std::vector<Sweep> sweeps(bool quick) {
    std::vector<Sweep> s;
    auto steps = [&](const std::string& t) {
        Sweep w{t, {}, stepSetting(1.0 / 32)};  // the reference --quality auto measures against
        for (double st : quick ? std::vector<double>{4, 2, 1, 0.5, 0.25, 0.125} : std::vector<double>{4, 2, 1, 0.5, 0.25, 0.125, 0.0625})
            w.settings.push_back(stepSetting(st));
        w.settings.push_back(stepSetting(1, 1));
        return w;
    };
    s.push_back(steps("ea"));
    s.push_back(steps("phong"));
    for (double st : {1.0, 0.5, 0.25}) s.back().settings.push_back(voxelGradientSetting(st));

    Sweep lao{"lao", {}, laoSetting(quick ? 32 : 256, 0.25)};
    for (uint32_t d : {4u, 8u, 16u, 32u}) lao.settings.push_back(laoSetting(d, 1));
    lao.settings.push_back(laoSetting(16, 0.5));
    if (!quick) lao.settings.push_back(laoSetting(64, 0.5));
    lao.settings.push_back(laoSetting(16, 1, 1));
    // A coarser cache: about spacing^3 fewer rays (docs/rendering.md, lao).
    lao.settings.push_back(laoSetting(16, 1, 0, 2));
    if (!quick) lao.settings.push_back(laoSetting(16, 1, 0, 4));
    s.push_back(std::move(lao));

    Sweep pwi{"pwi", {}, pwiSetting(1.0 / 16, 8)};  // as --quality auto
    for (double st : {2.0, 1.0, 0.5, 0.25, 0.125}) pwi.settings.push_back(pwiSetting(st, 8));
    pwi.settings.push_back(pwiSetting(1, 4));
    pwi.settings.push_back(pwiSetting(1, 8, 1));
    s.push_back(std::move(pwi));

    Sweep sh{"sh", {}, shSetting(4, 2, quick ? 128 : 256)};
    for (uint32_t b : {2u, 3u, 4u}) sh.settings.push_back(shSetting(b, 4, 64));
    sh.settings.push_back(shSetting(3, 8, 64));
    sh.settings.push_back(shSetting(3, 2, 64));
    sh.settings.push_back(shSetting(3, 4, 16));
    sh.settings.push_back(shSetting(3, 4, 64, 1));
    s.push_back(std::move(sh));

    Sweep path{"path", {}, std::nullopt};
    for (uint32_t spp : quick ? std::vector<uint32_t>{1, 4, 16, 64} : std::vector<uint32_t>{1, 4, 16, 64, 256})
        path.settings.push_back(pathSetting(spp, 11));
    s.push_back(std::move(path));
    return s;
}

struct BenchArgs {
    std::string out = "svi-bench", data, scenes, techniques, image;
    bool quick = false, images = false;
    uint64_t size = 0;
    uint32_t referenceSpp = 0;
    int dataLevel = -1;  // -1: 2 with --quick, else 0
};

struct Plan {
    std::vector<SceneSpec> scenes;
    std::vector<Sweep> sweeps;
    uint32_t width = 0, height = 0, referenceSpp = 0;
    uint64_t size = 0;
    uint32_t dataLevel = 0;  // the store level the data sets are rendered from (their level 0 for the run)
};

std::vector<std::string> splitList(const std::string& text) {
    std::vector<std::string> out;
    std::stringstream ss(text);
    for (std::string item; std::getline(ss, item, ',');)
        if (!item.empty()) out.push_back(item);
    return out;
}

Plan planBench(const BenchArgs& a) {
    Plan p;
    p.size = a.size ? a.size : a.quick ? 48 : 96;
    if (p.size < 8 || p.size > 512) throw InputError("", "--scene-size", std::to_string(p.size) + " is outside 8..512");
    const uint32_t side = a.quick ? 128 : 256;
    p.width = p.height = side;
    if (!a.image.empty()) {
        const size_t x = a.image.find_first_of("xX");
        auto side = [&](const std::string& t) {
            const double v = sparse::parseNumber(t, "--size");
            if (v != std::floor(v) || v < 16 || v > 4096)
                throw InputError("", "--size", "'" + a.image + "': expected WxH with 16..4096 pixels per side");
            return uint32_t(v);
        };
        if (x == std::string::npos) throw InputError("", "--size", "'" + a.image + "': expected WxH, e.g. 128x128");
        p.width = side(a.image.substr(0, x));
        p.height = side(a.image.substr(x + 1));
    }
    p.referenceSpp = a.referenceSpp ? a.referenceSpp : a.quick ? 1024 : 4096;
    if (p.referenceSpp < 2 || p.referenceSpp % 2) throw InputError("", "--reference-spp", "must be an even number >= 2");
    if (a.dataLevel < -1 || a.dataLevel > 8) throw InputError("", "--data-level", "must be 0 to 8");
    p.dataLevel = a.dataLevel >= 0 ? uint32_t(a.dataLevel) : a.quick ? 2 : 0;

    const auto wanted = splitList(a.scenes);
    for (const auto& w : wanted) {
        bool known = false;
        for (const auto& s : sceneSpecs()) known |= s.name == w;
        if (!known) {
            std::string names;
            for (const auto& s : sceneSpecs()) names += (names.empty() ? "" : ", ") + s.name;
            throw InputError("", "--scenes", "unknown scene '" + w + "' (known: " + names + ")");
        }
    }
    for (const auto& s : sceneSpecs()) {
        if (!wanted.empty() && std::find(wanted.begin(), wanted.end(), s.name) == wanted.end()) continue;
        if (!s.generated.empty()) {
            p.scenes.push_back(s);
            continue;
        }
        if (a.data.empty()) continue;
        if (!std::filesystem::exists(std::filesystem::path(a.data) / s.dataFile)) {
            std::fprintf(stderr, "svi bench: skipping %s: %s not found under %s\n", s.name.c_str(), s.dataFile.c_str(),
                         a.data.c_str());
            continue;
        }
        p.scenes.push_back(s);
    }
    if (p.scenes.empty()) throw InputError("", "--scenes", "no scene to run (data sets need --data DIR)");

    const auto techs = splitList(a.techniques);
    for (const auto& t : techs) illumination::findTechnique(t, "--techniques");
    for (auto& w : sweeps(a.quick))
        if (techs.empty() || std::find(techs.begin(), techs.end(), w.technique) != techs.end()) p.sweeps.push_back(std::move(w));
    return p;
}

std::string machineDescription() {
    std::string cpu = "unknown CPU";
    std::ifstream is("/proc/cpuinfo");
    for (std::string line; std::getline(is, line);)
        if (line.rfind("model name", 0) == 0) {
            cpu = line.substr(line.find(':') + 2);
            break;
        }
    uint64_t memKiB = 0;
    std::ifstream mi("/proc/meminfo");
    for (std::string line; std::getline(mi, line);)
        if (line.rfind("MemTotal:", 0) == 0) memKiB = std::stoull(line.substr(9));
    utsname u{};
    ::uname(&u);
    std::ostringstream o;
    o << cpu << ", " << std::thread::hardware_concurrency() << " threads, " << (memKiB >> 20) << " GiB, " << u.sysname
      << " " << u.release;
    return o.str();
}

// What one render gave: the image and its costs.
struct Measured {
    std::vector<float> rgba;
    double firstImageSeconds = 0, updateSeconds = 0, frameSeconds = 0, poolSeconds = 0;
    // Pool build + cache update + a frame with warm pipelines: what a new
    // image costs after a transfer-function change (the charts' time).
    double imageSeconds() const { return poolSeconds + updateSeconds + frameSeconds; }
    uint64_t accountedBytes = 0, cacheBytes = 0;
};

// Renders the scene's view with `fs` after `setting`: a pool built anew (its
// own ledger, so the peak is this run's), the technique's cache updated, one
// frame; time to first image is all of it, wall clock, pipeline creation
// included the first time a technique's constants are used. The frame time
// comes from a second frame (the cache then up to date, the pipeline
// built), except for path, whose frame is all its work.
class Runner {
public:
    /// `baseLevel`: the store level that stands for level 0 in this run.
    Runner(gpu::Context& ctx, const sparse::Store& store, const render::TransferFunction& tf, uint32_t baseLevel)
        : renderer_(ctx), store_(store), tf_(tf), baseLevel_(baseLevel) {}
    Runner(const Runner&) = delete;
    Runner& operator=(const Runner&) = delete;

    /// A pool built anew for probing (the auto chooser renders on it).
    render::Renderer& prepare(const render::FrameSettings& fs) {
        rebuild(fs, 0);
        return renderer_;
    }

    Measured run(render::FrameSettings fs, const Setting& setting) {
        if (setting.apply) setting.apply(fs);
        const auto t0 = Clock::now();
        const double pool = rebuild(fs, setting.level);
        render::FrameResult r = renderer_.render(fs);
        Measured m;
        m.firstImageSeconds = since(t0);
        m.poolSeconds = pool;
        m.updateSeconds = r.updateSeconds;
        m.frameSeconds = r.frameSeconds;
        if (fs.technique->name() != "path") m.frameSeconds = renderer_.render(fs).frameSeconds;
        m.accountedBytes = ledger_->peak();
        m.cacheBytes = r.cacheBytes;
        m.rgba = std::move(r.rgba);
        return m;
    }

private:
    // The pool for `fs` at `relative` levels above the base, in a ledger of
    // its own (so the peak is this run's); returns the seconds it took.
    double rebuild(const render::FrameSettings& fs, uint32_t relative) {
        auto ledger = std::make_unique<streaming::MemoryBudget>(0);
        streaming::PoolOptions po;
        po.level = std::min<uint32_t>(baseLevel_ + relative, uint32_t(store_.info().levels.size() - 1));
        po.memory = ledger.get();
        po.reserveBytes = render::frameReserveBytes(fs.width, fs.height);
        po.cacheBytesPerVoxel = fs.technique->cacheBytesPerVoxel(fs.params, store_.info().brickSize);
        po.reserveBytes += fs.technique->cacheFixedBytes(fs.params, store_.info(), po.stream);
        po.lodTolerance = fs.lodTolerance;  // an auto choice's cut, built once and timed with the pool
        po.lodView = render::lodViewOf(fs);
        const auto t0 = Clock::now();
        renderer_.setVolume(store_, tf_, po);  // releases the previous run's pool into its ledger
        ledger_ = std::move(ledger);
        return since(t0);
    }
    // Declared first, destroyed last: the ledger outlives the pool and the
    // caches the renderer built in it.
    std::unique_ptr<streaming::MemoryBudget> ledger_;
    render::Renderer renderer_;
    const sparse::Store& store_;
    const render::TransferFunction& tf_;
    uint32_t baseLevel_ = 0;
};

struct Distance {
    double rmse = 0, ssim = 1;
};
Distance distance(const std::vector<float>& image, const std::vector<float>& reference, uint32_t w, uint32_t h) {
    return {render::relativeRmse(image, reference), render::ssim(image, reference, w, h)};
}
json toJson(const Distance& d) {
    return {{"relative_rmse", std::isfinite(d.rmse) ? json(d.rmse) : json(nullptr)}, {"ssim", d.ssim}};
}

// One run's record in bench.json.
json runJson(const std::string& technique, const Setting& s, const Measured& m, const Distance& lit, const Distance& own) {
    return {{"technique", technique},
            {"setting", s.label},
            {"params", s.params},
            {"level", s.level},
            {"first_image_seconds", m.firstImageSeconds},
            {"image_seconds", m.imageSeconds()},
            {"pool_build_seconds", m.poolSeconds},
            {"update_seconds", m.updateSeconds},
            {"frame_seconds", m.frameSeconds},
            {"accounted_bytes", m.accountedBytes},
            {"cache_bytes", m.cacheBytes},
            {"error", {{"lit", toJson(lit)}, {"own", toJson(own)}}}};
}

// The technique's points that no other point beats in both time and error,
// by increasing time.
std::vector<render::ChartPoint> paretoFront(std::vector<render::ChartPoint> pts) {
    std::sort(pts.begin(), pts.end(), [](auto& a, auto& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
    std::vector<render::ChartPoint> front;
    for (const auto& p : pts)
        if (std::isfinite(p.y) && p.y > 0 && (front.empty() || p.y < front.back().y)) front.push_back(p);
    return front;
}

// How many times longer than the front an image of error `e` took: the
// front's time at e interpolated in log-log between its points (< 1: the
// point lies below the front; NaN beyond the front's error range).
double frontTimeRatio(const std::vector<render::ChartPoint>& front, double t, double e) {
    for (size_t i = 1; i < front.size(); ++i) {
        const auto &a = front[i - 1], &b = front[i];  // a faster and worse than b
        if (e <= a.y && e >= b.y) {
            const double f = a.y == b.y ? 0 : std::log(a.y / e) / std::log(a.y / b.y);
            return t / std::exp(std::log(a.x) + f * std::log(b.x / a.x));
        }
    }
    if (!front.empty() && e >= front.front().y) return t / front.front().x;
    return std::nan("");
}

const std::array<uint8_t, 3> kColors[] = {{110, 110, 110}, {31, 119, 180}, {44, 160, 44},
                                          {214, 39, 40},   {148, 103, 189}, {255, 127, 14}};

void writeCharts(const std::string& dir, const json& scene, const Plan& plan) {
    for (const std::string which : {"lit", "own"}) {
        render::Chart c;
        c.title = scene["name"].get<std::string>() + ": error against " +
                  (which == "lit" ? "the lit reference" : "each technique's own reference");
        char sub[256];
        std::snprintf(sub, sizeof sub, "%ux%u, %s; lit reference: path, single scattering, %u spp",
                      plan.width, plan.height, scene["store"].get<std::string>().c_str(), plan.referenceSpp);
        c.subtitle = sub;
        c.xLabel = "time to an image (s)";
        c.yLabel = "relative RMSE";
        size_t k = 0;
        for (const auto& sw : plan.sweeps) {
            render::ChartSeries s;
            s.label = sw.technique;
            s.color = kColors[k++ % std::size(kColors)];
            for (const auto& run : scene["runs"]) {
                if (run["technique"] != sw.technique) continue;
                const auto& e = run["error"][which]["relative_rmse"];
                if (e.is_null()) continue;
                (run.contains("auto") ? s.rings : s.points).push_back({run["image_seconds"].get<double>(), e.get<double>()});
            }
            s.line = paretoFront(s.points);
            if (!s.points.empty()) c.series.push_back(std::move(s));
        }
        if (which == "lit") c.rules.push_back({scene["lit_reference"]["noise_relative_rmse"].get<double>(), "reference noise"});
        writeChartPng((std::filesystem::path(dir) / (scene["name"].get<std::string>() + "-" + which + ".png")).string(), c);
    }
}

void writeJson(const std::string& path, const json& j) {
    const std::string partial = path + ".partial";
    {
        std::ofstream os(partial);
        if (!os) throw IoError("cannot write " + path);
        os << j.dump(1) << "\n";
        if (!os) throw IoError("cannot write " + path);
    }
    std::filesystem::rename(partial, path);
}

int runBench(const BenchArgs& a) {
    const Plan plan = planBench(a);
    std::filesystem::create_directories(a.out);
    if (a.images) std::filesystem::create_directories(std::filesystem::path(a.out) / "images");
    const auto work = std::filesystem::temp_directory_path() / ("svi-bench-" + std::to_string(::getpid()));
    std::filesystem::create_directories(work);
    struct Cleanup {
        std::filesystem::path p;
        ~Cleanup() { std::filesystem::remove_all(p); }
    } cleanup{work};

    auto ctxResult = gpu::Context::create({});
    if (!ctxResult) {
        std::fprintf(stderr, "svi bench: no Vulkan device: %s\n", ctxResult.error().text().c_str());
        return kFailure;
    }
    gpu::Context& ctx = *ctxResult.value();
    json all = {{"machine", machineDescription()},
                {"device", ctx.deviceDescription()},
                {"commit", kBuildCommit},
                {"quick", a.quick},
                {"image", {{"width", plan.width}, {"height", plan.height}}},
                {"light", kLight},
                {"lit_model", "path tracing, single scattering (--bounces 1): the directional light plus the uniform environment ka*La"},
                {"error_measures", "relative RMSE of premultiplied linear RGB over black; SSIM of displayed sRGB luma"},
                {"scenes", json::array()}};
    const std::string jsonPath = (std::filesystem::path(a.out) / "bench.json").string();
    const auto benchStart = Clock::now();

    for (size_t si = 0; si < plan.scenes.size(); ++si) {
        const SceneSpec& spec = plan.scenes[si];
        const std::string storePath = (work / (spec.name + ".vdb")).string();
        std::string storeText;
        if (!spec.generated.empty()) {
            auto src = sparse::makeScene(spec.generated, plan.size);
            sparse::writeStore(*src, storePath);
            storeText = "generated " + std::to_string(plan.size) + "^3";
        } else {
            auto src = sparse::openVolume((std::filesystem::path(a.data) / spec.dataFile).string());
            sparse::writeStore(*src, storePath);
            storeText = spec.dataFile;
        }
        auto store = sparse::Store::open(storePath);
        const auto& info = store->info();
        const auto tf = render::TransferFunction::fromArgument(spec.tf, info.valueRange);
        std::fprintf(stderr, "svi bench: scene %zu/%zu %s (%s, %llux%llux%llu, tf %s)\n", si + 1, plan.scenes.size(),
                     spec.name.c_str(), storeText.c_str(), (unsigned long long)info.dims[0],
                     (unsigned long long)info.dims[1], (unsigned long long)info.dims[2], spec.tf.c_str());

        render::FrameSettings base;
        base.width = plan.width;
        base.height = plan.height;
        base.lights = {illumination::parseLight(kLight, "light")};
        base.params.path.bounces = 1;
        base.params.environment = nullptr;  // uniform: ka*La, the ambient of the others
        render::CameraPlacement cp;
        cp.view = spec.view;
        cp.up = spec.up;
        const auto geo = render::geometryOf(info);
        base.camera = render::placeCamera(cp, geo.boxMin, geo.boxMax);

        const uint32_t baseLevel =
            spec.generated.empty() ? std::min<uint32_t>(plan.dataLevel, uint32_t(info.levels.size() - 1)) : 0;
        const auto& levelDims = info.levels[baseLevel].dims;
        if (baseLevel) {
            std::fprintf(stderr, "svi bench:   rendered from store level %u (%llux%llux%llu) as its finest (--data-level)\n",
                         baseLevel, (unsigned long long)levelDims[0], (unsigned long long)levelDims[1],
                         (unsigned long long)levelDims[2]);
            storeText += " from level " + std::to_string(baseLevel) + " (" + std::to_string(levelDims[0]) + "x" +
                         std::to_string(levelDims[1]) + "x" + std::to_string(levelDims[2]) + ")";
        }
        Runner runner(ctx, *store, tf, baseLevel);
        // The lit reference: two halves with different seeds; their
        // difference estimates the noise the reference itself still has.
        render::FrameSettings pathFs = base;
        pathFs.technique = &illumination::findTechnique("path");
        const auto t0 = Clock::now();
        Measured h1 = runner.run(pathFs, pathSetting(plan.referenceSpp / 2, 1));
        Measured h2 = runner.run(pathFs, pathSetting(plan.referenceSpp / 2, 2));
        std::vector<float> lit(h1.rgba.size());
        for (size_t i = 0; i < lit.size(); ++i) lit[i] = 0.5f * (h1.rgba[i] + h2.rgba[i]);
        const double noise = 0.5 * render::relativeRmse(h1.rgba, h2.rgba);
        const double refSeconds = since(t0);
        const std::string refPng = (std::filesystem::path(a.out) / (spec.name + "-reference.png")).string();
        render::writePng(refPng, plan.width, plan.height, lit, base.background);
        std::fprintf(stderr, "svi bench:   lit reference: path %u spp in %.1f s, its noise %.2e relative RMSE\n",
                     plan.referenceSpp, refSeconds, noise);

        json scene = {{"name", spec.name},
                      {"store", storeText},
                      {"dims", {info.dims[0], info.dims[1], info.dims[2]}},
                      {"base_level", baseLevel},
                      {"base_level_dims", {levelDims[0], levelDims[1], levelDims[2]}},
                      {"transfer_function", spec.tf},
                      {"camera", base.camera.describe()},
                      {"lit_reference", {{"technique", "path"}, {"spp", plan.referenceSpp}, {"bounces", 1}, {"seconds", refSeconds},
                                         {"noise_relative_rmse", noise}, {"image", spec.name + "-reference.png"}}},
                      {"own_references", json::object()},
                      {"runs", json::array()}};

        for (const Sweep& sw : plan.sweeps) {
            render::FrameSettings fs = base;
            fs.technique = &illumination::findTechnique(sw.technique);
            std::vector<float> own;
            if (sw.own) {
                const Measured m = runner.run(fs, *sw.own);
                own = m.rgba;
                scene["own_references"][sw.technique] = {{"setting", sw.own->label}, {"params", sw.own->params},
                                                         {"seconds", m.firstImageSeconds},
                                                         {"error_lit", toJson(distance(own, lit, plan.width, plan.height))}};
                std::fprintf(stderr, "svi bench:   %s own reference (%s) in %.1f s\n", sw.technique.c_str(),
                             sw.own->label.c_str(), m.firstImageSeconds);
            } else {
                own = lit;
            }
            for (const Setting& s : sw.settings) {
                const Measured m = runner.run(fs, s);
                const Distance dl = distance(m.rgba, lit, plan.width, plan.height);
                std::string imageName;
                if (a.images) {
                    imageName = "images/" + spec.name + "-" + sw.technique + "-" + std::to_string(&s - sw.settings.data()) + ".png";
                    render::writePng((std::filesystem::path(a.out) / imageName).string(), plan.width, plan.height, m.rgba,
                                     base.background);
                }
                const Distance dOwn = distance(m.rgba, own, plan.width, plan.height);
                scene["runs"].push_back(runJson(sw.technique, s, m, dl, dOwn));
                if (!imageName.empty()) scene["runs"].back()["image"] = imageName;
                std::fprintf(stderr,
                             "svi bench:   %-6s %-32s image %6.2f s (update %5.2f, frame %5.2f), %7.2f MiB, "
                             "error %.2e lit / %.2e own, SSIM %.3f\n",
                             sw.technique.c_str(), s.label.c_str(), m.imageSeconds(), m.updateSeconds, m.frameSeconds,
                             double(m.accountedBytes) / 1048576.0, dl.rmse, dOwn.rmse, dl.ssim);
            }
            // path's choices take thousands of samples per pixel for these
            // targets (minutes per scene here): `svi render` makes them.
            if (!render::hasAutoQuality(*fs.technique) || fs.technique->name() == "path") continue;
            // --quality auto at two targets, against the front just measured.
            std::vector<render::ChartPoint> own_points;
            for (const auto& run : scene["runs"])
                if (run["technique"] == sw.technique && !run["error"]["own"]["relative_rmse"].is_null())
                    own_points.push_back({run["image_seconds"].get<double>(), run["error"]["own"]["relative_rmse"].get<double>()});
            const auto front = paretoFront(own_points);
            // One measurement serves both targets; its time is each choice's cost.
            const auto t0 = Clock::now();
            const render::QualityFit fit = render::measureQuality(runner.prepare(fs), fs);
            const double chooseSeconds = since(t0);
            for (double target : {0.05, 0.01}) {
                const render::QualityChoice choice = render::chooseQuality(fit, target);
                char label[32];
                std::snprintf(label, sizeof label, "auto %g: ", target);
                json params = json::object();
                for (const auto& [p, v] : choice.settings) params[p.substr(2)] = v;
                const Setting chosen{label + choice.label(), params, 0,
                                     [&](render::FrameSettings& f) { render::applyQuality(f, choice); }};
                const Measured m = runner.run(fs, chosen);
                const Distance dl = distance(m.rgba, lit, plan.width, plan.height);
                const Distance dOwn = distance(m.rgba, own, plan.width, plan.height);
                const double ratio = frontTimeRatio(front, m.imageSeconds(), dOwn.rmse);
                scene["runs"].push_back(runJson(sw.technique, chosen, m, dl, dOwn));
                scene["runs"].back()["auto"] = {{"target_error", target}, {"predicted_error", choice.predictedError},
                                                {"predicted_seconds", choice.predictedSeconds},
                                                {"choose_seconds", chooseSeconds}, {"reason", choice.reason},
                                                {"front_time_ratio", std::isfinite(ratio) ? json(ratio) : json(nullptr)}};
                std::fprintf(stderr,
                             "svi bench:   %-6s %-32s image %6.2f s, error %.2e own (target %g, predicted %.2e); "
                             "%.2f x the front's time; choosing took %.1f s\n",
                             sw.technique.c_str(), chosen.label.c_str(), m.imageSeconds(), dOwn.rmse, target,
                             choice.predictedError, ratio, chooseSeconds);
            }
        }
        writeCharts(a.out, scene, plan);
        all["scenes"].push_back(std::move(scene));
        all["seconds"] = since(benchStart);
        writeJson(jsonPath, all);  // after every scene: an interrupted run keeps what it measured
    }
    std::fprintf(stderr, "svi bench: wrote %s and the charts <scene>-lit.png, <scene>-own.png in %s (%s)\n",
                 jsonPath.c_str(), a.out.c_str(), formatSeconds(since(benchStart)).c_str());
    return kOk;
}

}  // namespace

void addBench(CLI::App& app, Commands& commands) {
    auto a = std::make_shared<BenchArgs>();
    auto* c = app.add_subcommand("bench",
                                 "Chart every technique's time against its error, against the path-traced reference "
                                 "and its own (docs/bench.md)");
    c->add_option("-o,--output", a->out, "Folder for bench.json, the charts and the reference images")->capture_default_str();
    c->add_flag("--quick", a->quick, "Generated scenes at 48^3, data sets from store level 2, 128x128 images, shorter sweeps");
    c->add_flag("--images", a->images, "Also write every run's image (images/<scene>-<technique>-<k>.png)");
    c->add_option("--data", a->data, "Folder of the shared data sets (engine, vtkjs_lidc2, colin27, smoke); absent ones are skipped");
    c->add_option("--scenes", a->scenes, "Comma-separated scenes (phantom, cloud, thin, engine, vtkjs_lidc2, colin27, smoke)");
    c->add_option("--techniques", a->techniques, "Comma-separated techniques (default: all)");
    c->add_option("--scene-size", a->size, "Side of the generated scenes in voxels (default 96; --quick 48)");
    c->add_option("--size", a->image, "Image size WxH (default 256x256; --quick 128x128)");
    c->add_option("--data-level", a->dataLevel,
                  "Store level the data sets are rendered from, standing for their level 0 (default 0; --quick 2)");
    c->add_option("--reference-spp", a->referenceSpp, "Samples per pixel of the lit reference (default 4096; --quick 1024)");
    commands.push_back({c, [a] { return runBench(*a); }});
}

}  // namespace svi::cli
