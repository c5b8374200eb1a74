// svi info STORE [--json]: what a store holds. The JSON keys are documented
// in docs/store-format.md and stable.
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>

#include "cli_common.h"
#include "illumination/cache_file.h"
#include "sparse/affine.h"
#include "sparse/errors.h"
#include "sparse/store.h"

namespace svi::cli {

namespace {

constexpr int kInfoHistogramBins = 64;

nlohmann::json toJson(const sparse::Store& store) {
    const auto& si = store.info();
    nlohmann::json j;
    j["format_version"] = sparse::kStoreFormatVersion;
    j["source"] = {{"file", si.sourcePath}, {"format", si.sourceFormat}};
    j["dims"] = si.dims;
    j["spacing"] = si.spacing;
    j["origin"] = si.origin;
    j["axes"] = si.axes;
    j["world_frame"] = si.worldFrame;
    // The level-0 index-to-world affine, row-major 4x4 acting on column
    // vectors (i, j, k, 1): what NIfTI's sform and ITK's direction say.
    nlohmann::json m = nlohmann::json::array();
    for (int r = 0; r < 3; ++r)
        m.push_back({si.axes[0][r] * si.spacing[0], si.axes[1][r] * si.spacing[1], si.axes[2][r] * si.spacing[2],
                     si.origin[r]});
    m.push_back({0, 0, 0, 1});
    j["index_to_world"] = m;
    j["value_type"] = std::string(sparse::nameOf(si.type));
    j["value_range"] = si.valueRange;
    j["background"] = si.background;
    j["brick_size"] = si.brickSize;
    j["file_bytes"] = si.fileBytes;
    j["nonfinite_voxels"] = si.nonFiniteVoxels;
    j["levels"] = nlohmann::json::array();
    for (size_t l = 0; l < si.levels.size(); ++l) {
        const auto& li = si.levels[l];
        j["levels"].push_back({{"level", l},
                               {"dims", li.dims},
                               {"bricks", li.bricks},
                               {"stored_bricks", li.storedBricks},
                               {"total_bricks", li.totalBricks},
                               {"bytes", li.storedBytes}});
    }
    j["histogram"] = {{"level", 0}, {"range", si.valueRange}, {"counts", store.histogram(0, kInfoHistogramBins)}};
    return j;
}

// The caches of the store's cache file (none: the file is absent); a
// section computed from other data than this store's is stale.
nlohmann::json cachesJson(const sparse::Store& store, const std::string& file) {
    if (file.empty() || !std::filesystem::exists(file)) return nullptr;
    const illumination::CacheFile cf(file);
    const uint64_t digest = illumination::storeDigest(store);
    nlohmann::json sections = nlohmann::json::array();
    for (const auto& s : cf.sections())
        sections.push_back({{"name", s.name},
                            {"bricks", s.records},
                            {"brick_bytes", uint64_t(s.recordWords) * 4},
                            {"bytes", s.records * s.recordWords * 4},
                            {"stored_bytes", s.storedBytes},
                            {"of_this_store", s.store == digest},
                            {"key", s.key}});
    return {{"file", file}, {"file_bytes", std::filesystem::file_size(file)}, {"sections", sections}};
}

void printCaches(const nlohmann::json& c) {
    if (c.is_null()) return;
    std::printf("caches       %s (%s)\n", c["file"].get<std::string>().c_str(),
                sparse::formatBytes(c["file_bytes"].get<uint64_t>()).c_str());
    for (const auto& s : c["sections"]) {
        std::printf("  %-20s %6llu bricks  %10s (%s stored)  %s\n", s["name"].get<std::string>().c_str(),
                    (unsigned long long)s["bricks"].get<uint64_t>(), sparse::formatBytes(s["bytes"].get<uint64_t>()).c_str(),
                    sparse::formatBytes(s["stored_bytes"].get<uint64_t>()).c_str(),
                    s["of_this_store"].get<bool>() ? "of this store" : "stale: computed from other data");
        std::printf("    %s\n", s["key"].get<std::string>().c_str());
    }
}

void printText(const sparse::Store& store) {
    const auto& si = store.info();
    std::printf("store        %s (%s)\n", store.path().c_str(), sparse::formatBytes(si.fileBytes).c_str());
    std::printf("source       %s (%s)\n", si.sourcePath.c_str(), si.sourceFormat.c_str());
    std::printf("dims         %llu x %llu x %llu\n", (unsigned long long)si.dims[0], (unsigned long long)si.dims[1],
                (unsigned long long)si.dims[2]);
    std::printf("spacing      %g, %g, %g\n", si.spacing[0], si.spacing[1], si.spacing[2]);
    std::printf("origin       %g, %g, %g\n", si.origin[0], si.origin[1], si.origin[2]);
    std::printf("axes         %s (world frame: %s)\n", sparse::describeAxes(si.axes).c_str(), si.worldFrame.c_str());
    std::printf("affine       world = A (i, j, k) + origin, A =\n");
    for (int r = 0; r < 3; ++r)
        std::printf("               [%10.6g %10.6g %10.6g] + %g\n", si.axes[0][r] * si.spacing[0],
                    si.axes[1][r] * si.spacing[1], si.axes[2][r] * si.spacing[2], si.origin[r]);
    std::printf("value type   %s, range [%g, %g], background %g\n", std::string(sparse::nameOf(si.type)).c_str(),
                si.valueRange[0], si.valueRange[1], si.background);
    if (si.nonFiniteVoxels) std::printf("non-finite   %llu voxels stored as background\n", (unsigned long long)si.nonFiniteVoxels);
    std::printf("brick size   %u^3 voxels (%s decoded)\n", si.brickSize, sparse::formatBytes(si.brickBytes()).c_str());
    std::printf("levels       %zu\n", si.levels.size());
    std::printf("  level  dims                 bricks stored/total   decoded bytes\n");
    for (size_t l = 0; l < si.levels.size(); ++l) {
        const auto& li = si.levels[l];
        char dims[64];
        std::snprintf(dims, sizeof dims, "%llux%llux%llu", (unsigned long long)li.dims[0], (unsigned long long)li.dims[1],
                      (unsigned long long)li.dims[2]);
        std::printf("  %5zu  %-20s %8llu / %-8llu   %s\n", l, dims, (unsigned long long)li.storedBricks,
                    (unsigned long long)li.totalBricks, sparse::formatBytes(li.storedBytes).c_str());
    }
    const auto h = store.histogram(0, 16);
    uint64_t peak = 1;
    for (auto c : h) peak = std::max(peak, c);
    std::printf("histogram    level 0, 16 bins over the value range (log scale)\n");
    const double w = (si.valueRange[1] - si.valueRange[0]) / 16;
    for (size_t b = 0; b < h.size(); ++b) {
        const int bar = h[b] ? int(1 + 39 * std::log(double(h[b])) / std::log(double(peak) + 1)) : 0;
        std::printf("  %12.5g  %-40s %llu\n", si.valueRange[0] + b * w, std::string(size_t(bar), '#').c_str(),
                    (unsigned long long)h[b]);
    }
}

}  // namespace

void addInfo(CLI::App& app, Commands& commands) {
    auto path = std::make_shared<std::string>();
    auto json = std::make_shared<bool>(false);
    auto cache = std::make_shared<std::string>();
    auto* c = app.add_subcommand("info", "Describe a store: geometry, type, levels, bricks, histogram, illumination caches");
    c->add_option("STORE", *path, "Store file")->required();
    c->add_flag("--json", *json, "machine-readable output (keys documented in docs/store-format.md)");
    c->add_option("--cache", *cache, "the cache file to list (default: STEM.svicache beside the store, when there)");
    commands.push_back({c, [path, json, cache] {
        auto store = sparse::Store::open(*path);
        if (!cache->empty() && !std::filesystem::exists(*cache)) throw InputError(*cache, "--cache", "no such file");
        const auto caches = cachesJson(*store, cache->empty() ? illumination::cacheFileBeside(*path) : *cache);
        if (*json) {
            auto j = toJson(*store);
            j["caches"] = caches;
            std::cout << j.dump(2) << "\n";
        } else {
            printText(*store);
            printCaches(caches);
        }
        return int(kOk);
    }});
}

}  // namespace svi::cli
