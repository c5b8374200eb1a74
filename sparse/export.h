// A store's level, or a region of it, out to the formats other tools read:
// one OpenVDB float grid named "density" (Blender, Houdini, vdb_render,
// pyopenvdb), a raw file, or a NRRD with the world geometry in its header.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "sparse/store.h"

namespace svi::sparse {

enum class ExportFormat { Vdb, Raw, Nrrd };

/// The format a path asks for: `forced` ("vdb", "raw", "nrrd") when given,
/// else the extension (.vdb, .raw, .nrrd). Throws InputError naming the
/// output (field "format") for anything else.
ExportFormat exportFormatFor(const std::string& path, const std::string& forced);

struct ExportOptions {
    Region region;             // what to write; wholeLevel() for all of a level
    /// Map the store's value range to [0, 1] (written as float): what
    /// renderers expect of a density. Off: the values as stored.
    bool normalize = false;
    /// Or any map of the values (written as float), such as a transfer
    /// function's extinction; `valueMeaning` says what it writes (the vdb
    /// grid's "svi:values" metadata). A value the map takes to the mapped
    /// background stays inactive in a vdb grid.
    std::function<float(double)> valueMap;
    std::string valueMeaning;
    uint64_t memoryBytes = 0;  // bound on what the export holds; 0: a quarter of physical memory
    std::string gridName = "density";
};

struct ExportSummary {
    Dims dims{0, 0, 0};         // voxels written (the region)
    std::string type;           // voxel type written ("f32" for vdb and normalized output)
    uint64_t activeVoxels = 0;  // vdb: voxels not equal to the background
    uint64_t heldBytes = 0;     // the working memory accounted against the bound
    uint64_t fileBytes = 0;
};

/// Writes the export through an AtomicFile: the output appears only when
/// complete. A vdb export holds its grid in memory (OpenVDB writes whole
/// grids): it needs about 4 bytes per voxel of the stored bricks inside the
/// region, and is refused before any output (InputError, field "--memory")
/// when that exceeds the bound; raw and NRRD stream one brick layer at a time.
ExportSummary exportStore(const Store&, const std::string& path, ExportFormat, const ExportOptions&);

}  // namespace svi::sparse
