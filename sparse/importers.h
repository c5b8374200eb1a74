// Importers: each opens a file and yields a SlabSource that reads it slab by
// slab. Format is chosen by extension, else by content (magic bytes).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sparse/slab_source.h"

namespace svi::sparse {

/// Options only the raw importer needs (and --grid for VDB). Unset fields of a
/// headered format come from its header.
struct ImportOptions {
    std::optional<Dims> dims;
    std::optional<ValueType> type;
    bool bigEndian = false;
    uint64_t headerBytes = 0;
    std::optional<Vec3d> spacing;
    std::string grid;    // VDB: grid name; empty = first scalar grid
    std::string format;  // force a format by name; empty = detect
};

/// Opens any supported file. Throws InputError for bad input; an unknown
/// format lists the known ones.
std::unique_ptr<SlabSource> openVolume(const std::string& path, const ImportOptions& = {});

/// "raw, nrrd, metaimage, nifti, vdb" with their extensions, for messages and --help.
std::string knownFormats();

std::unique_ptr<SlabSource> openRaw(const std::string& path, const ImportOptions&);
std::unique_ptr<SlabSource> openNrrd(const std::string& path, const ImportOptions&);
std::unique_ptr<SlabSource> openMetaImage(const std::string& path, const ImportOptions&);
std::unique_ptr<SlabSource> openNifti(const std::string& path, const ImportOptions&);
std::unique_ptr<SlabSource> openVdb(const std::string& path, const ImportOptions&);
/// A multi-page TIFF, or a folder of single-page TIFFs (natural name order).
std::unique_ptr<SlabSource> openTiff(const std::string& path, const ImportOptions&);
/// A DICOM series: a folder of single-frame slices (or one slice's file).
std::unique_ptr<SlabSource> openDicom(const std::string& path, const ImportOptions&);
/// A DICOM series given as its files (any order; each must be a DICOM
/// image of the one series).
std::unique_ptr<SlabSource> openDicomFiles(const std::vector<std::string>& files, const ImportOptions&);

}  // namespace svi::sparse
