// Independent decodes of the real data sets in ../shared/data: each file's
// voxels read from its bytes with what ../shared/data/README.md (and, for
// smoke.vdb, smoke.vdb.vdb_print.txt) states about it (grid, type, byte order,
// where the voxels start). They share nothing with sparse/'s importers: no
// header parser, no reader, no slab source, so the import and conversion
// tests compare svi with something that is not svi.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "sparse/types.h"

namespace svi::test {

struct RawVolume {
    sparse::Dims dims{};
    sparse::ValueType type = sparse::ValueType::U8;
    std::vector<std::byte> bytes;  // x fastest, then y, then z; little-endian
};

/// The data set under ../shared/data named by its folder-relative path
/// ("vtk_headsq/quarter.nhdr", "opensci/engine.nii.gz", ...); nothing when the
/// data folder is absent. Throws std::runtime_error for a name it does not know.
std::optional<RawVolume> decodeShared(const std::string& relative);

}  // namespace svi::test
