// svi export STORE OUT: a level (or a region of it) for other tools: one
// OpenVDB float grid "density", a raw file, or a NRRD (sparse/export.h).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "cli_common.h"
#include "render/transfer_function.h"
#include "sparse/errors.h"
#include "sparse/export.h"
#include "sparse/store.h"

namespace svi::cli {

namespace {

struct ExportArgs {
    std::string store, output, format, region, memory, tf, grid = "density";
    uint32_t level = 0;
    bool normalize = false;
};

int runExport(const ExportArgs& a) {
    const auto format = sparse::exportFormatFor(a.output, a.format);
    auto store = sparse::Store::open(a.store);
    const auto& info = store->info();
    if (a.level >= info.levels.size())
        throw InputError("", "--level", "the store has levels 0.." + std::to_string(info.levels.size() - 1) + ", not " +
                                            std::to_string(a.level));
    if (a.grid.empty()) throw InputError("", "--grid", "the grid needs a name");
    sparse::ExportOptions o;
    o.region = a.region.empty() ? sparse::wholeLevel(info, a.level) : sparse::parseRegion(info, a.level, a.region, "--region");
    o.normalize = a.normalize;
    if (!a.tf.empty()) {
        if (a.normalize) throw InputError("", "--tf", "writes extinction; --normalize writes the values: choose one");
        // The renderer's medium (docs/rendering.md): sigma_t per world unit,
        // the same at every level, with delta_ref the smallest level-0 spacing.
        const auto tf = render::TransferFunction::fromArgument(a.tf, info.valueRange);
        const double deltaRef = *std::min_element(info.spacing.begin(), info.spacing.end());
        o.valueMap = [tf, deltaRef](double v) {
            return float(-std::log1p(-std::min(tf.evaluate(v).a, 0.999999)) / deltaRef);
        };
        o.valueMeaning = "extinction sigma_t per world unit under the transfer function " + a.tf;
    }
    o.gridName = a.grid;
    if (!a.memory.empty()) o.memoryBytes = sparse::parseByteSize(a.memory, "--memory");
    removeOnInterrupt(sparse::partialPathFor(a.output));
    const auto s = sparse::exportStore(*store, a.output, format, o);
    std::printf("%s: level %u, %llux%llux%llu %s voxels", a.output.c_str(), a.level, (unsigned long long)s.dims[0],
                (unsigned long long)s.dims[1], (unsigned long long)s.dims[2], s.type.c_str());
    if (format == sparse::ExportFormat::Vdb)
        std::printf(", grid '%s' with %llu active voxels", a.grid.c_str(), (unsigned long long)s.activeVoxels);
    if (format == sparse::ExportFormat::Raw)
        std::printf(" (read back with --dims %llu,%llu,%llu --type %s)", (unsigned long long)s.dims[0],
                    (unsigned long long)s.dims[1], (unsigned long long)s.dims[2], s.type.c_str());
    std::printf(", %s\n", sparse::formatBytes(s.fileBytes).c_str());
    return kOk;
}

}  // namespace

void addExport(CLI::App& app, Commands& commands) {
    auto a = std::make_shared<ExportArgs>();
    auto* c = app.add_subcommand("export", "Write a level of a store, or a region of it, as an OpenVDB grid (.vdb), "
                                           "raw voxels (.raw) or NRRD (.nrrd)");
    c->add_option("STORE", a->store, "Store to read")->required();
    c->add_option("OUT", a->output, "Output: .vdb (one float grid), .raw or .nrrd")->required();
    c->add_option("--format", a->format, "vdb|raw|nrrd (default: from OUT's extension)");
    c->add_option("--level", a->level, "pyramid level to write (0: full resolution)")->capture_default_str();
    c->add_option("--region", a->region, "X,Y,Z,SX,SY,SZ: origin and size in voxels of the level (default: all)");
    c->add_flag("--normalize", a->normalize, "map the store's value range to [0,1] (float), as renderers expect a density");
    c->add_option("--tf", a->tf,
                  "write extinction instead of values: sigma_t = -ln(1 - alpha(v)) / delta_ref per world unit under "
                  "this transfer function (a preset or a .json file), the medium svi renders");
    c->add_option("--grid", a->grid, "vdb: name of the grid")->capture_default_str();
    c->add_option("--memory", a->memory, "bound on working memory, e.g. 512M (default: a quarter of RAM)");
    commands.push_back({c, [a] { return runExport(*a); }});
}

}  // namespace svi::cli
