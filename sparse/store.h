// The multiresolution brick store ("flat blocking", Ljung et al. 2006): one
// OpenVDB file holding level 0 and a 2x pyramid above it, every level cut into
// bricks of brickSize^3 voxels, empty bricks not stored, each stored brick
// with its statistics. docs/store-format.md describes the bytes.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "sparse/slab_source.h"
#include "sparse/types.h"

namespace svi::sparse {

/// Bins of every brick histogram: equal bins over the brick's own min..max
/// (docs/store-format.md), so a brick's values get all of them wherever they
/// lie; readers take bin b as the value min + (max - min) * (b + 0.5) / 32.
/// 32 bins: finer than the features of typical transfer functions, 128 bytes
/// per brick.
constexpr int kHistogramBins = 32;

/// Version 2 added the axes (svi:axis_i/j/k) and svi:world_frame; version 1
/// stores are still read, with identity axes.
constexpr uint32_t kStoreFormatVersion = 2;

/// Default bound of the reader's chunk cache. The cache holds where each leaf
/// buffer of an open chunk lies (8 bytes a leaf: 512 bytes per 32^3 brick,
/// 130 KiB for a dense chunk of 16 x 16 bricks); a read of a chunk that is
/// not open first parses the chunk's topology again.
constexpr uint64_t kDefaultReaderCacheBytes = 64ull << 20;

/// A brick of one level: brick coordinates at that level (voxel / brickSize).
struct BrickKey {
    uint32_t level = 0;
    uint32_t x = 0, y = 0, z = 0;
    friend bool operator==(const BrickKey&, const BrickKey&) = default;
};

/// The bricks of a finer level that one brick covers: 2^(level - finer) per
/// axis, clipped to that level's grid `dims` ([lo, hi) per axis). With
/// finer 0 and the page table's dims: the page entries the brick maps to.
struct CoveredBricks {
    std::array<uint32_t, 3> lo{}, hi{};
    /// f(x, y, z) for each, x fastest.
    template <class F>
    void forEach(F&& f) const {
        for (uint32_t z = lo[2]; z < hi[2]; ++z)
            for (uint32_t y = lo[1]; y < hi[1]; ++y)
                for (uint32_t x = lo[0]; x < hi[0]; ++x) f(x, y, z);
    }
    /// Whether pred(x, y, z) holds for one of them (stops at the first).
    template <class P>
    bool any(P&& pred) const {
        for (uint32_t z = lo[2]; z < hi[2]; ++z)
            for (uint32_t y = lo[1]; y < hi[1]; ++y)
                for (uint32_t x = lo[0]; x < hi[0]; ++x)
                    if (pred(x, y, z)) return true;
        return false;
    }
};
inline CoveredBricks coveredBricks(const BrickKey& key, uint32_t finer, const std::array<uint32_t, 3>& dims) {
    const uint32_t n = 1u << (key.level - finer);
    const uint32_t k[3] = {key.x, key.y, key.z};
    CoveredBricks c;
    for (int a = 0; a < 3; ++a) {
        c.lo[a] = std::min(k[a] * n, dims[a]);
        c.hi[a] = std::min((k[a] + 1) * n, dims[a]);
    }
    return c;
}

struct BrickStats {
    double min = 0, max = 0;  // over the brick's voxels inside the volume
    uint32_t checksum = 0;    // CRC-32 of the decoded brick payload (brickSize^3 voxels)
    std::array<uint32_t, kHistogramBins> histogram{};  // voxel counts per bin over min..max
};

struct LevelInfo {
    Dims dims;                  // voxels of this level
    std::array<uint32_t, 3> bricks;  // bricks along x, y, z
    uint64_t totalBricks = 0;
    uint64_t storedBricks = 0;
    uint64_t storedBytes = 0;   // decoded payload bytes of the stored bricks
};

struct StoreInfo {
    Dims dims;            // level 0
    ValueType type;
    Vec3d spacing, origin;
    std::array<Vec3d, 3> axes{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};  // axes[a]: unit world direction of index axis a
    std::string worldFrame = "as stored";    // VolumeInfo::worldFrame
    uint32_t brickSize = 32;
    std::array<double, 2> valueRange{0, 0};  // over all level-0 voxels
    double background = 0;                   // value of every voxel not stored
    std::vector<LevelInfo> levels;
    std::string sourcePath, sourceFormat;
    uint64_t nonFiniteVoxels = 0;            // NaN/Inf in the source, stored as background
    uint64_t fileBytes = 0;

    uint64_t brickBytes() const { return uint64_t(brickSize) * brickSize * brickSize * bytesOf(type); }
    /// Bin of a value (clamped) among kHistogramBins equal bins over
    /// valueRange: the binning of Store::histogram(level, kHistogramBins).
    /// Brick histograms bin over each brick's own range instead.
    int histogramBin(double v) const;
};

/// What the reader's chunk-grid cache holds (see Store::setCacheLimit).
struct ReaderCacheStats {
    uint64_t limitBytes = 0;     // the bound set by setCacheLimit
    uint64_t bytes = 0;          // held now: the leaf indexes of the open chunks
    uint64_t peakBytes = 0;      // most held at once, after any read returned
    uint64_t chunksOpened = 0;   // chunk grids indexed (each parses the chunk's topology)
    uint64_t chunksDropped = 0;  // chunk indexes released
    uint64_t bytesRead = 0;      // file bytes read to check chunk bodies (each chunk once; re-opens
                                 // read the topology and leaf headers again, reads the leaves a brick needs)
};

/// Read-only access to a store. Thread-safe.
class Store {
public:
    /// Opens and validates a store; throws InputError naming the file and what is wrong.
    static std::unique_ptr<Store> open(const std::string& path);
    ~Store();

    const StoreInfo& info() const;
    const std::string& path() const;

    /// Stats of a brick, or nothing when the brick is not stored (all background).
    std::optional<BrickStats> stats(const BrickKey&) const;

    /// Stored bricks of one level, in z, y, x order.
    std::vector<BrickKey> storedBricks(uint32_t level) const;

    /// Decodes a brick into `out` (brickBytes(): brickSize^3 voxels, x fastest,
    /// native type). Voxels outside the volume and unstored bricks read as
    /// background. Throws CorruptBrick when the payload fails its checksum.
    /// Reads of different threads decode concurrently (the lock is held only
    /// to find, or index, the brick's chunk).
    void read(const BrickKey&, std::span<std::byte> out) const;

    /// Histogram of all voxels of a level (unstored ones count as background)
    /// in `bins` equal bins over info().valueRange. Rebinned from the brick
    /// histograms: each brick bin counts at its centre, so a bin edge may be
    /// off by up to one brick bin.
    std::vector<uint64_t> histogram(uint32_t level, int bins) const;

    /// Bounds the reader's cache of open chunk grids in bytes. A read decodes
    /// its brick's leaf buffers straight from the file (pread: the file's
    /// pages stay in the page cache, outside this process) into `out`; per
    /// open chunk the cache keeps only where each leaf buffer lies, parsed
    /// once from the chunk's topology. After a read returns, the open chunks
    /// hold at most `bytes` (least recently used dropped first, the one just
    /// read too when it alone is larger). Default kDefaultReaderCacheBytes.
    /// Const like read(): it tunes the cache, not the store.
    void setCacheLimit(uint64_t bytes) const;
    ReaderCacheStats cacheStats() const;

    /// World-space transform of a level: voxel (i,j,k) of level l sits at
    /// origin + sum_a axes[a] * spacing[a] * (2^l * idx[a] + (2^l - 1) / 2).
    Vec3d voxelToWorld(uint32_t level, const Vec3d& ijk) const;

private:
    struct Impl;
    explicit Store(std::unique_ptr<Impl>);
    std::unique_ptr<Impl> impl_;
};

/// A box of voxels of one level: [origin, origin + size) along x, y, z.
struct Region {
    uint32_t level = 0;
    Dims origin{0, 0, 0};
    Dims size{0, 0, 0};
};

/// The whole of a level as a Region.
Region wholeLevel(const StoreInfo&, uint32_t level);

/// Decodes the voxels of a region into `out` (voxelCount(size) voxels of the
/// native type, x fastest), brick by brick: it holds one brick beside `out`,
/// never the level. Unstored bricks read as background. Throws InputError
/// (field "level" or "region") when the region is empty or leaves the level,
/// and when `out` has the wrong size.
void readRegion(const Store&, const Region&, std::span<std::byte> out);

/// Throws InputError (naming `file` and `field`) unless the region is a
/// non-empty box inside an existing level.
void checkRegion(const StoreInfo&, const Region&, const std::string& file, const std::string& field);

/// Parses "X,Y,Z,SX,SY,SZ" (origin and size in voxels of `level`) into a
/// Region, checked against the store; `option` names it in errors.
Region parseRegion(const StoreInfo&, uint32_t level, const std::string& text, const std::string& option);

struct WriteOptions {
    uint32_t brickSize = 32;
    uint64_t memoryBytes = 0;              // 0: a quarter of physical memory
    double background = 0;
    std::optional<double> emptyThreshold;  // bricks with max <= threshold are not stored
    /// Called with (slices of level 0 done, total) as conversion proceeds.
    std::function<void(uint64_t, uint64_t)> progress;
};

struct WriteSummary {
    StoreInfo info;
    uint64_t peakBufferBytes = 0;  // largest working memory the writer accounted
};

/// Converts a slab source into a store at `path`, streaming: the writer holds
/// a few brick layers per level, never the volume. The file is written to a
/// temporary name in the same folder and renamed when complete.
WriteSummary writeStore(SlabSource& source, const std::string& path, const WriteOptions& = {});

/// The first difference between two stores' geometry, brick sets, stats or
/// payloads, or nothing when they hold the same data.
std::optional<std::string> firstDifference(const Store& a, const Store& b);

/// The temporary name writeStore uses for `target` while writing (same folder,
/// hidden, not ending in .vdb), so callers can remove it on interruption.
std::string partialPathFor(const std::string& target);

/// Physical memory of this machine in bytes.
uint64_t physicalMemoryBytes();

}  // namespace svi::sparse
