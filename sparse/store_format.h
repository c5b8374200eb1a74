// Private to sparse/: the names and byte layouts shared by the store writer
// and reader. docs/store-format.md is the user-facing description; keep the
// two in step.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <string>
#include <vector>

#include "sparse/store.h"

namespace svi::sparse::format {

// File-level metadata (written before any grid, so only what is known before
// the first voxel is read).
inline const char* const kFormat = "svi:format";            // string "svi-store"
inline const char* const kFormatName = "svi-store";
inline const char* const kVersion = "svi:format_version";   // int32
inline const char* const kSourceFile = "svi:source_file";   // string
inline const char* const kSourceFormat = "svi:source_format";
inline const char* const kDims = "svi:dims";                // vec3i, level 0
inline const char* const kSpacing = "svi:spacing";          // vec3d
inline const char* const kOrigin = "svi:origin";            // vec3d, world position of voxel (0,0,0)
inline const char* const kValueType = "svi:value_type";     // string "u8", ...
inline const char* const kLevels = "svi:levels";            // int32
inline const char* const kBrickSize = "svi:brick_size";     // int32
inline const char* const kChunkBricks = "svi:chunk_bricks"; // int32, bricks per chunk grid along x and y
inline const char* const kBackground = "svi:background";    // double
inline const char* const kEmptyThreshold = "svi:empty_threshold";  // double, optional

// The index grid, written last, carries what is known only at the end.
inline const char* const kIndexGrid = "svi.index";
inline const char* const kBrickTable = "svi:brick_table";   // BrickTableMetadata
inline const char* const kValueRange = "svi:value_range";   // vec2d
inline const char* const kNonFinite = "svi:nonfinite_voxels";  // int64

/// Chunk grids hold chunkBricks x chunkBricks x 1 bricks of one level; the
/// chunk of a brick is (x / chunkBricks, y / chunkBricks, z).
std::string chunkGridName(uint32_t level, uint32_t cx, uint32_t cy, uint32_t cz);

/// One record of the brick table. Little-endian on disk, 168 bytes:
///   u32 level, u32 x, u32 y, u32 z, f64 min, f64 max, u32 crc32,
///   u32 reserved (0), u32 histogram[kHistogramBins]
struct BrickRecord {
    BrickKey key;
    BrickStats stats;
};
constexpr size_t kBrickRecordBytes = 4 * 4 + 8 * 2 + 4 * 2 + 4 * kHistogramBins;

/// The brick table as an OpenVDB metadata value of its own type, so that the
/// whole store is one .vdb file that OpenVDB's tools can read (they show it as
/// "<binary data>"). Layout: magic "SVIBRICK", u32 version, u64 count, records.
class BrickTableMetadata final : public openvdb::Metadata {
public:
    static constexpr const char* kTypeName = "svi_brick_table";
    std::vector<BrickRecord> records;

    openvdb::Name typeName() const override { return kTypeName; }
    openvdb::Metadata::Ptr copy() const override;
    void copy(const openvdb::Metadata& other) override;
    std::string str() const override;
    bool asBool() const override { return !records.empty(); }
    openvdb::Index32 size() const override;

    static openvdb::Metadata::Ptr create() { return std::make_shared<BrickTableMetadata>(); }

protected:
    void readValue(std::istream&, openvdb::Index32 numBytes) override;
    void writeValue(std::ostream&) const override;
};

/// openvdb::initialize() plus our metadata type; safe to call repeatedly.
void initialize();

/// Number of levels: level l+1 halves level l (rounding up) until one brick covers the volume.
uint32_t levelCount(const Dims& dims, uint32_t brickSize);
Dims levelDims(const Dims& dims, uint32_t level);

/// CRC-32 (zlib polynomial) of a decoded brick payload.
uint32_t checksum(const void* data, size_t bytes);

}  // namespace svi::sparse::format
