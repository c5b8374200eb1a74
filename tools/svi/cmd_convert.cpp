// svi convert INPUT... STORE: any supported volume into a brick store, streaming.
#include <cmath>
#include <cstdio>

#include "cli_common.h"
#include "sparse/errors.h"
#include "sparse/importers.h"
#include "sparse/number_list.h"
#include "sparse/store.h"

namespace svi::cli {

namespace {

struct ConvertArgs {
    std::vector<std::string> inputs;  // one volume, or the files of one DICOM series
    std::string output, dims, type, endian = "little", spacing, grid, format, memory;
    uint64_t headerBytes = 0;
    uint32_t brick = 32;
    double background = 0;
    std::optional<double> threshold;
    bool inMemory = false;
};

int runConvert(ConvertArgs a) {
    if (a.inputs.size() < 2) throw InputError("", "STORE", "is required: svi convert INPUT... STORE");
    a.output = a.inputs.back();
    a.inputs.pop_back();
    sparse::ImportOptions io;
    if (!a.dims.empty()) {
        const auto d = sparse::parseNumbers<3>(a.dims, "--dims", "X,Y,Z");
        for (int i = 0; i < 3; ++i)
            if (!(d[i] >= 1 && d[i] <= 9.0e15 && d[i] == std::floor(d[i])))
                throw InputError("", "--dims", "dimensions must be positive whole numbers, got '" + a.dims + "'");
        io.dims = sparse::Dims{uint64_t(d[0]), uint64_t(d[1]), uint64_t(d[2])};
    }
    if (!a.type.empty()) {
        io.type = sparse::parseValueType(a.type);
        if (!io.type) throw InputError("", "--type", "unknown type '" + a.type + "'; known: " + sparse::valueTypeNames());
    }
    if (a.endian != "little" && a.endian != "big")
        throw InputError("", "--endian", "must be 'little' or 'big', got '" + a.endian + "'");
    io.bigEndian = a.endian == "big";
    io.headerBytes = a.headerBytes;
    if (!a.spacing.empty()) io.spacing = sparse::parseNumbers<3>(a.spacing, "--spacing", "SX,SY,SZ");
    io.grid = a.grid;
    io.format = a.format;

    sparse::WriteOptions wo;
    wo.brickSize = a.brick;
    wo.background = a.background;
    wo.emptyThreshold = a.threshold;
    if (!a.memory.empty()) wo.memoryBytes = sparse::parseByteSize(a.memory, "--memory");

    // Several inputs: the slices of one DICOM series (e.g. series/*.dcm).
    std::unique_ptr<sparse::SlabSource> source;
    if (a.inputs.size() == 1) {
        source = sparse::openVolume(a.inputs.front(), io);
    } else {
        if (!a.format.empty() && a.format != "dicom")
            throw InputError("", "INPUT", "several inputs are read as one DICOM series, not --format " + a.format);
        source = sparse::openDicomFiles(a.inputs, io);
    }
    const auto& vi = source->info();
    // --in-memory: read the whole volume first, then convert from memory.
    // The reference path for checking that streaming changes nothing.
    std::vector<std::byte> whole;
    if (a.inMemory) {
        whole.resize(sparse::voxelCount(vi.dims) * sparse::bytesOf(vi.type));
        source->readSlices(vi.dims[2], whole);
        source = sparse::memorySource(vi, whole);
    }
    const uint64_t sliceBytes = source->info().dims[0] * source->info().dims[1] * sparse::bytesOf(source->info().type);
    Progress progress("converting", source->info().dims[2] * sliceBytes, "B");
    wo.progress = [&](uint64_t done, uint64_t) { progress.update(done * sliceBytes); };
    removeOnInterrupt(sparse::partialPathFor(a.output));
    const auto summary = sparse::writeStore(*source, a.output, wo);
    const auto& si = summary.info;
    uint64_t stored = 0, total = 0;
    for (const auto& l : si.levels) { stored += l.storedBricks; total += l.totalBricks; }
    char line[512];
    std::snprintf(line, sizeof line, "%s: %llux%llux%llu %s, %zu levels, %llu of %llu bricks stored, %s%s",
                  a.output.c_str(), (unsigned long long)si.dims[0], (unsigned long long)si.dims[1],
                  (unsigned long long)si.dims[2], std::string(sparse::nameOf(si.type)).c_str(), si.levels.size(),
                  (unsigned long long)stored, (unsigned long long)total, sparse::formatBytes(si.fileBytes).c_str(),
                  si.nonFiniteVoxels ? (", " + std::to_string(si.nonFiniteVoxels) + " NaN/Inf voxels stored as background").c_str() : "");
    progress.finish(line);
    return kOk;
}

}  // namespace

void addConvert(CLI::App& app, Commands& commands) {
    auto a = std::make_shared<ConvertArgs>();
    auto* c = app.add_subcommand("convert", "Convert a volume (" + sparse::knownFormats() + ") into a brick store");
    // One positional list: CLI11 gives a list positional every argument, so
    // the store is split off its end in runConvert.
    c->add_option("INPUT... STORE", a->inputs,
                  "the source volume (a file, a folder of TIFF or DICOM slices, or the DICOM files of one series), "
                  "then the store to write (.vdb)")
        ->required();
    c->add_option("--dims", a->dims, "raw: voxels along x,y,z, e.g. 256,256,128");
    c->add_option("--type", a->type, "raw: u8|i8|u16|i16|u32|i32|f32|f64");
    c->add_option("--endian", a->endian, "raw: little|big")->capture_default_str();
    c->add_option("--header-bytes", a->headerBytes, "raw: bytes to skip before the voxels")->capture_default_str();
    c->add_option("--spacing", a->spacing, "voxel spacing SX,SY,SZ (overrides the header)");
    c->add_option("--grid", a->grid, "vdb: name of the scalar grid (default: the first)");
    c->add_option("--format", a->format, "force the input format: raw|nrrd|metaimage|nifti|vdb|tiff|dicom");
    c->add_option("--brick", a->brick, "brick size in voxels: 8|16|32|64")->capture_default_str();
    c->add_option("--memory", a->memory, "working-memory budget, e.g. 512M (default: a quarter of RAM)");
    c->add_option("--background", a->background, "value of voxels that are not stored")->capture_default_str();
    c->add_option("--threshold", a->threshold, "also leave out bricks whose maximum is <= this value");
    c->add_flag("--in-memory", a->inMemory, "read the whole source into memory first (reference path for tests)");
    commands.push_back({c, [a] { return runConvert(*a); }});
}

}  // namespace svi::cli
