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
// Version 2: the unit world direction of each index axis (vec3d each) and
// the world frame's name (string, "RAS" or "as stored").
inline const char* const kAxis[3] = {"svi:axis_i", "svi:axis_j", "svi:axis_k"};
inline const char* const kWorldFrame = "svi:world_frame";
inline const char* const kValueType = "svi:value_type";     // string "u8", ...
inline const char* const kLevels = "svi:levels";            // int32
inline const char* const kBrickSize = "svi:brick_size";     // int32
inline const char* const kChunkBricks = "svi:chunk_bricks"; // int32, bricks per chunk grid along x and y
inline const char* const kBackground = "svi:background";    // double
inline const char* const kEmptyThreshold = "svi:empty_threshold";  // double, optional

// The index grid, written last, carries what is known only at the end.
inline const char* const kIndexGrid = "svi.index";
inline const char* const kIndexTable = "svi:index_table";   // IndexTableMetadata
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

/// One record of the chunk table, 40 bytes: u32 level, u32 cx, u32 cy, u32 cz,
/// u64 offset, u64 bytes, u32 crc32, u32 reserved. [offset, offset + bytes)
/// is the chunk grid's serialised body in the file (its metadata, transform,
/// topology and leaf buffers); the reader checks its CRC before OpenVDB
/// parses a byte of it, because OpenVDB does not survive corrupt leaf data.
struct ChunkRecord {
    uint32_t level = 0, cx = 0, cy = 0, cz = 0;
    uint64_t offset = 0, bytes = 0;
    uint32_t crc = 0;
};
constexpr size_t kChunkRecordBytes = 4 * 4 + 8 * 2 + 4 * 2;

/// The brick and chunk tables as an OpenVDB metadata value of its own type,
/// so that the whole store is one .vdb file that OpenVDB's tools can read
/// (they show it as "<binary data>"). Layout: magic "SVIINDEX", u32 version,
/// u64 brick count, brick records, u64 chunk count, chunk records.
class IndexTableMetadata final : public openvdb::Metadata {
public:
    static constexpr const char* kTypeName = "svi_index_table";
    std::vector<BrickRecord> bricks;
    std::vector<ChunkRecord> chunks;

    openvdb::Name typeName() const override { return kTypeName; }
    openvdb::Metadata::Ptr copy() const override;
    void copy(const openvdb::Metadata& other) override;
    std::string str() const override;
    bool asBool() const override { return !bricks.empty(); }
    openvdb::Index32 size() const override;

    static openvdb::Metadata::Ptr create() { return std::make_shared<IndexTableMetadata>(); }

protected:
    void readValue(std::istream&, openvdb::Index32 numBytes) override;
    void writeValue(std::ostream&) const override;
};

/// The affine map taking a grid's index coordinates to world, for a grid
/// whose voxel (i,j,k) covers `scale` level-0 voxels per axis starting at
/// level-0 voxel scale * (i,j,k): its centre lies at level-0 index
/// scale * (i,j,k) + (scale - 1) / 2 (Store::voxelToWorld for scale 2^level).
openvdb::math::Transform::Ptr gridTransform(const Vec3d& spacing, const Vec3d& origin, const std::array<Vec3d, 3>& axes,
                                            double scale);

/// openvdb::initialize() plus our metadata type; safe to call repeatedly.
void initialize();

/// Number of levels: level l+1 halves level l (rounding up) until one brick covers the volume.
uint32_t levelCount(const Dims& dims, uint32_t brickSize);
Dims levelDims(const Dims& dims, uint32_t level);

/// CRC-32 (zlib polynomial) of a decoded brick payload.
uint32_t checksum(const void* data, size_t bytes);
/// Continues a CRC-32 over more bytes: checksumAppend(checksum(a), b) == checksum(a + b).
uint32_t checksumAppend(uint32_t crc, const void* data, size_t bytes);

/// OpenVDB allocates every length its header declares (a string, a metadata
/// value) before reading the bytes, so four damaged bytes can make it fill
/// gigabytes. This walks what OpenVDB parses first (the file header, the file
/// metadata, the grid descriptors, each grid's metadata and transform name)
/// and throws InputError(path, "header", ...) when a length or count exceeds
/// the bytes left in the file, or the file format is older than 222 (OpenVDB
/// 2.x, another header layout) or newer than this OpenVDB's. `stream`: as io::Stream reads the file (grids
/// inline after their descriptors), else as io::File does, which also
/// requires grid offsets (without them io::File parses every grid whole).
void checkVdbHeader(const std::string& path, bool stream);

}  // namespace svi::sparse::format
