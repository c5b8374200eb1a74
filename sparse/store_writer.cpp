// The streaming store writer. One pass over the source, front to back:
//
//   source slices -> level 0 layer buffer (brickSize slices)
//                      |  every 2 slices: 2x2x2 box filter -> level 1 layer buffer -> ...
//                      '- when a layer is full: cut into bricks, drop empty ones,
//                         compute stats, write one chunk grid per tile of bricks
//
// Each level holds one layer of brickSize slices, so the working set is about
// 4/3 * dims.x * dims.y * brickSize voxels, plus one chunk grid being written.
// Grids go to the file as soon as they are complete (StoreArchive below), so
// no level is ever held whole.
#include <openvdb/io/Archive.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/openvdb.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <type_traits>

#include "sparse/atomic_file.h"
#include "sparse/errors.h"
#include "sparse/store.h"
#include "sparse/store_format.h"

namespace svi::sparse {

namespace {

namespace fs = std::filesystem;

/// Chunk grids span this many voxels along x and y (brickSize along z): large
/// enough that a 2048^3 store needs a few hundred grids, not thousands, small
/// enough that one chunk tree (<= 64 MiB of int32 for 64-voxel bricks) fits
/// any sensible --memory.
constexpr uint32_t kChunkVoxels = 512;

/// Chunk grids built at once. More would use more cores but hold more chunk
/// trees in memory (each up to 512 x 512 x brickSize voxels); the working-set
/// estimate below counts this many.
constexpr size_t kParallelChunks = 2;

/// OpenVDB grid type that holds a native type exactly. OpenVDB registers no
/// 8- or 16-bit grids; integer voxels go to Int32/Int64 grids, whose leaf
/// buffers Blosc (with byte shuffle) compresses to about the native size.
template <class T> struct GridFor;
template <> struct GridFor<uint8_t> { using type = openvdb::Int32Grid; };
template <> struct GridFor<int8_t> { using type = openvdb::Int32Grid; };
template <> struct GridFor<uint16_t> { using type = openvdb::Int32Grid; };
template <> struct GridFor<int16_t> { using type = openvdb::Int32Grid; };
template <> struct GridFor<int32_t> { using type = openvdb::Int32Grid; };
template <> struct GridFor<uint32_t> { using type = openvdb::Int64Grid; };
template <> struct GridFor<float> { using type = openvdb::FloatGrid; };
template <> struct GridFor<double> { using type = openvdb::DoubleGrid; };

/// Writes an OpenVDB file one grid at a time. io::Archive::write wants all
/// grids at once; its protected writeHeader/writeGrid let a subclass emit a
/// grid as soon as it is built and free it before building the next.
class StoreArchive : public openvdb::io::Archive {
public:
    StoreArchive(std::ostream& os, int fd, std::string path) : os_(os), fd_(fd), path_(std::move(path)) {
        setCompression(hasBloscCompression() ? (openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK)
                                             : (openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK));
        setGridStatsMetadataEnabled(false);  // the brick table carries our statistics
    }

    void begin(const openvdb::MetaMap& fileMeta) {
        streamMeta_ = std::make_shared<openvdb::io::StreamMetadata>();
        openvdb::io::setStreamMetadataPtr(os_, streamMeta_, /*transfer=*/false);
        openvdb::io::setDataCompression(os_, compression());
        openvdb::io::setWriteGridStatsMetadata(os_, false);
        writeHeader(os_, /*seekable=*/true);
        fileMeta.writeMeta(os_);
        countPos_ = os_.tellp();
        int32_t zero = 0;
        os_.write(reinterpret_cast<const char*>(&zero), sizeof zero);  // patched in end()
    }

    /// Writes a grid; returns where its body lies in the file and the body's CRC.
    format::ChunkRecord add(const openvdb::GridBase::ConstPtr& grid) {
        openvdb::io::GridDescriptor gd(grid->getName(), grid->type(), grid->saveFloatAsHalf());
        writeGrid(gd, grid, os_, /*seekable=*/true);
        openvdb::io::setDataCompression(os_, compression());
        ++count_;
        format::ChunkRecord rec;
        rec.offset = uint64_t(gd.getGridPos());
        rec.bytes = uint64_t(gd.getEndPos() - gd.getGridPos());
        rec.crc = crcOfWritten(rec.offset, rec.bytes);
        return rec;
    }

    void end() {
        auto endPos = os_.tellp();
        os_.seekp(countPos_);
        os_.write(reinterpret_cast<const char*>(&count_), sizeof count_);
        os_.seekp(endPos);
    }

private:
    /// CRC of bytes just written, read back through the page cache: the
    /// archive writes a grid body in one sequential run, but through
    /// OpenVDB's own stream calls, so there is no place to hash it on the way.
    uint32_t crcOfWritten(uint64_t offset, uint64_t bytes) {
        os_.flush();
        std::vector<char> buf(1 << 20);
        uint32_t crc = format::checksum(nullptr, 0);
        while (bytes > 0) {
            const ssize_t n = ::pread(fd_, buf.data(), std::min<uint64_t>(bytes, buf.size()), off_t(offset));
            if (n <= 0) throw IoError("cannot read back " + path_ + " to checksum it: " + std::strerror(errno));
            crc = format::checksumAppend(crc, buf.data(), size_t(n));
            bytes -= uint64_t(n);
            offset += uint64_t(n);
        }
        return crc;
    }

    std::ostream& os_;
    int fd_;
    std::string path_;
    openvdb::io::StreamMetadata::Ptr streamMeta_;
    std::streampos countPos_{};
    int32_t count_ = 0;
};

template <class T>
class Writer {
public:
    using GridT = typename GridFor<T>::type;
    using GridValue = typename GridT::ValueType;

    Writer(SlabSource& src, StoreArchive& archive, const WriteOptions& opt, StoreInfo& out)
        : src_(src), info_(src.info()), archive_(archive), opt_(opt), out_(out) {
        B_ = opt.brickSize;
        chunkBricks_ = std::max<uint32_t>(1, kChunkVoxels / B_);
        background_ = T(opt.background);
        const uint32_t L = format::levelCount(info_.dims, B_);
        levels_.resize(L);
        for (uint32_t l = 0; l < L; ++l) {
            Level& lv = levels_[l];
            lv.dims = format::levelDims(info_.dims, l);
            lv.layer.assign(lv.dims[0] * lv.dims[1] * B_, background_);
            LevelInfo li;
            li.dims = lv.dims;
            for (int a = 0; a < 3; ++a) li.bricks[a] = uint32_t((lv.dims[a] + B_ - 1) / B_);
            li.totalBricks = uint64_t(li.bricks[0]) * li.bricks[1] * li.bricks[2];
            out_.levels.push_back(li);
        }
    }

    uint32_t chunkBricks() const { return chunkBricks_; }

    void run() {
        const Dims& d = info_.dims;
        const uint64_t sliceVoxels = d[0] * d[1];
        for (uint64_t z = 0; z < d[2]; ++z) {
            T* slot = levels_[0].layer.data() + (z % B_) * sliceVoxels;
            src_.readSlices(1, std::span<std::byte>(reinterpret_cast<std::byte*>(slot), sliceVoxels * sizeof(T)));
            if constexpr (std::is_floating_point_v<T>) sanitize(slot, sliceVoxels);
            accumulateRange(slot, sliceVoxels);
            sliceArrived(0, z);
            if (opt_.progress) opt_.progress(z + 1, d[2]);
        }
        out_.valueRange = {haveRange_ ? rangeMin_ : 0.0, haveRange_ ? rangeMax_ : 0.0};
    }

    std::vector<format::BrickRecord>& records() { return records_; }
    std::vector<format::ChunkRecord>& chunks() { return chunks_; }

private:
    struct Level {
        Dims dims;
        std::vector<T> layer;  // brickSize slices; slice z lives at z % brickSize
    };

    void sanitize(T* v, uint64_t n) {
        for (uint64_t i = 0; i < n; ++i)
            if (!std::isfinite(v[i])) { v[i] = background_; ++out_.nonFiniteVoxels; }
    }

    void accumulateRange(const T* v, uint64_t n) {
        auto [lo, hi] = std::minmax_element(v, v + n);
        if (!haveRange_) { rangeMin_ = double(*lo); rangeMax_ = double(*hi); haveRange_ = true; }
        rangeMin_ = std::min(rangeMin_, double(*lo));
        rangeMax_ = std::max(rangeMax_, double(*hi));
    }

    /// Slice z of level l is in its layer buffer: pass it up the pyramid and
    /// emit the brick layer when it is complete.
    void sliceArrived(uint32_t l, uint64_t z) {
        Level& lv = levels_[l];
        if (l + 1 < levels_.size()) {
            // The 2x box filter pairs slices (2k, 2k+1); an odd last slice pairs
            // with itself (edge clamp). Both lie in one layer since B_ is even.
            const bool last = (z + 1 == lv.dims[2]);
            if (z % 2 == 1 || last) downsample(l, z - (z % 2), z);
        }
        if (z % B_ == B_ - 1 || z + 1 == lv.dims[2]) emitLayer(l, uint32_t(z / B_));
    }

    void downsample(uint32_t l, uint64_t z0, uint64_t z1) {
        const Level& src = levels_[l];
        Level& dst = levels_[l + 1];
        const uint64_t sx = src.dims[0], sy = src.dims[1];
        const uint64_t dz = z0 / 2;
        const T* a = src.layer.data() + (z0 % B_) * sx * sy;
        const T* b = src.layer.data() + (z1 % B_) * sx * sy;
        T* out = dst.layer.data() + (dz % B_) * dst.dims[0] * dst.dims[1];
        for (uint64_t j = 0; j < dst.dims[1]; ++j) {
            const uint64_t j0 = 2 * j, j1 = std::min(2 * j + 1, sy - 1);
            for (uint64_t i = 0; i < dst.dims[0]; ++i) {
                const uint64_t i0 = 2 * i, i1 = std::min(2 * i + 1, sx - 1);
                double sum = 0;
                for (const T* s : {a, b})
                    sum += double(s[j0 * sx + i0]) + double(s[j0 * sx + i1]) + double(s[j1 * sx + i0]) +
                           double(s[j1 * sx + i1]);
                out[j * dst.dims[0] + i] = average(sum);
            }
        }
        sliceArrived(l + 1, dz);
    }

    static T average(double sum8) {
        const double mean = sum8 / 8.0;
        if constexpr (std::is_floating_point_v<T>) return T(mean);
        else return T(std::llround(mean));  // round half away from zero: stays in T's range
    }

    /// A chunk grid built from one tile of bricks, with the records of its
    /// stored bricks, waiting to be written in order.
    struct Tile {
        uint32_t cx = 0, cy = 0;
        typename GridT::Ptr grid;
        std::vector<format::BrickRecord> records;
    };

    /// Cuts the completed layer bz of level l into bricks and writes them as
    /// chunk grids of chunkBricks_ x chunkBricks_ bricks. Tiles are built in
    /// parallel, a batch of kParallelChunks at a time (that bounds the chunk
    /// trees alive at once), and written in tile order so the file does not
    /// depend on thread timing.
    void emitLayer(uint32_t l, uint32_t bz) {
        LevelInfo& li = out_.levels[l];
        std::vector<Tile> tiles;
        for (uint32_t cy = 0; cy * chunkBricks_ < li.bricks[1]; ++cy)
            for (uint32_t cx = 0; cx * chunkBricks_ < li.bricks[0]; ++cx) tiles.push_back({cx, cy, nullptr, {}});
        for (size_t first = 0; first < tiles.size(); first += kParallelChunks) {
            const size_t last = std::min(tiles.size(), first + kParallelChunks);
            tbb::parallel_for(first, last, [&](size_t t) { buildTile(l, bz, tiles[t]); });
            for (size_t t = first; t < last; ++t) {
                Tile& tile = tiles[t];
                if (!tile.grid) continue;
                format::ChunkRecord rec = archive_.add(tile.grid);
                rec.level = l;
                rec.cx = tile.cx;
                rec.cy = tile.cy;
                rec.cz = bz;
                chunks_.push_back(rec);
                li.storedBricks += tile.records.size();
                li.storedBytes += tile.records.size() * brickVoxels() * sizeof(T);
                records_.insert(records_.end(), tile.records.begin(), tile.records.end());
                tile = Tile{};  // frees the chunk tree
            }
        }
    }

    size_t brickVoxels() const { return size_t(B_) * B_ * B_; }

    void buildTile(uint32_t l, uint32_t bz, Tile& tile) const {
        const LevelInfo& li = out_.levels[l];
        std::vector<T> brick(brickVoxels());
        for (uint32_t by = tile.cy * chunkBricks_; by < std::min(li.bricks[1], (tile.cy + 1) * chunkBricks_); ++by)
            for (uint32_t bx = tile.cx * chunkBricks_; bx < std::min(li.bricks[0], (tile.cx + 1) * chunkBricks_); ++bx) {
                const BrickKey key{l, bx, by, bz};
                auto rec = extractBrick(key, brick);
                if (!rec) continue;
                if (!tile.grid) tile.grid = newChunkGrid(l, tile.cx, tile.cy, bz);
                insertBrick(*tile.grid, key, brick);
                tile.records.push_back(*rec);
            }
    }

    /// Voxels of a brick that lie inside its level: [0, n) along each axis.
    std::array<uint32_t, 3> insideExtent(const BrickKey& k) const {
        const Dims& d = levels_[k.level].dims;
        const uint64_t o[3] = {uint64_t(k.x) * B_, uint64_t(k.y) * B_, uint64_t(k.z) * B_};
        std::array<uint32_t, 3> n;
        for (int a = 0; a < 3; ++a) n[a] = uint32_t(std::min<uint64_t>(B_, d[a] - o[a]));
        return n;
    }

    /// Copies a brick into `brick` (background outside the volume); returns
    /// its record when it is stored.
    std::optional<format::BrickRecord> extractBrick(const BrickKey& key, std::vector<T>& brick) const {
        const Level& lv = levels_[key.level];
        const uint64_t nx = lv.dims[0], ny = lv.dims[1];
        const auto n = insideExtent(key);
        std::fill(brick.begin(), brick.end(), background_);
        T lo = std::numeric_limits<T>::max(), hi = std::numeric_limits<T>::lowest();
        bool allBackground = true;
        for (uint32_t k = 0; k < n[2]; ++k)
            for (uint32_t j = 0; j < n[1]; ++j) {
                const uint64_t z = uint64_t(key.z) * B_ + k, y = uint64_t(key.y) * B_ + j;
                const T* row = lv.layer.data() + ((z % B_) * ny + y) * nx + uint64_t(key.x) * B_;
                T* dst = brick.data() + (size_t(k) * B_ + j) * B_;
                std::copy(row, row + n[0], dst);
                for (uint32_t i = 0; i < n[0]; ++i) {
                    lo = std::min(lo, row[i]);
                    hi = std::max(hi, row[i]);
                    allBackground &= (row[i] == background_);
                }
            }
        if (allBackground || (opt_.emptyThreshold && double(hi) <= *opt_.emptyThreshold)) return std::nullopt;

        format::BrickRecord rec;
        rec.key = key;
        rec.stats.min = double(lo);
        rec.stats.max = double(hi);
        rec.stats.checksum = format::checksum(brick.data(), brick.size() * sizeof(T));
        const double span = rec.stats.max - rec.stats.min;
        // bin = (v - min) / span * 32, divided first: a value on a bin's lower
        // edge (min + span * i / 32) lands in bin i exactly, as
        // docs/store-format.md says; multiplying by a rounded 32 / span put
        // some of them in bin i - 1.
        for (uint32_t k = 0; k < n[2]; ++k)
            for (uint32_t j = 0; j < n[1]; ++j) {
                const T* row = brick.data() + (size_t(k) * B_ + j) * B_;
                for (uint32_t i = 0; i < n[0]; ++i) {
                    const int bin = span > 0 ? int((double(row[i]) - rec.stats.min) / span * kHistogramBins) : 0;
                    rec.stats.histogram[std::min(bin, kHistogramBins - 1)]++;
                }
            }
        return rec;
    }

    typename GridT::Ptr newChunkGrid(uint32_t l, uint32_t cx, uint32_t cy, uint32_t cz) const {
        auto grid = GridT::create(GridValue(background_));
        grid->setName(format::chunkGridName(l, cx, cy, cz));
        grid->setTransform(format::gridTransform(info_.spacing, info_.origin, info_.axes, double(1u << l)));
        grid->insertMeta("svi:level", openvdb::Int32Metadata(int32_t(l)));
        if constexpr (std::is_floating_point_v<T>) grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        return grid;
    }

    /// Writes a brick into its chunk grid leaf by leaf (a brick is a whole
    /// number of 8^3 leaves), activating only voxels inside the volume.
    void insertBrick(GridT& grid, const BrickKey& key, const std::vector<T>& brick) const {
        using LeafT = typename GridT::TreeType::LeafNodeType;
        constexpr uint32_t D = LeafT::DIM;  // leaves store z fastest: offset = x*64 + y*8 + z
        const auto n = insideExtent(key);
        auto& tree = grid.tree();
        for (uint32_t lz = 0; lz < n[2]; lz += D)
            for (uint32_t ly = 0; ly < n[1]; ly += D)
                for (uint32_t lx = 0; lx < n[0]; lx += D) {
                    const openvdb::Coord origin(int(key.x * B_ + lx), int(key.y * B_ + ly), int(key.z * B_ + lz));
                    LeafT* leaf = tree.touchLeaf(origin);
                    auto* v = leaf->buffer().data();
                    const uint32_t mx = std::min(D, n[0] - lx), my = std::min(D, n[1] - ly), mz = std::min(D, n[2] - lz);
                    const bool whole = mx == D && my == D && mz == D;
                    if (whole) leaf->setValuesOn();
                    for (uint32_t i = 0; i < mx; ++i)
                        for (uint32_t j = 0; j < my; ++j)
                            for (uint32_t k = 0; k < mz; ++k) {
                                const uint32_t offset = i * D * D + j * D + k;
                                v[offset] = GridValue(brick[(size_t(lz + k) * B_ + (ly + j)) * B_ + (lx + i)]);
                                if (!whole) leaf->setValueOn(offset);
                            }
                }
    }

    SlabSource& src_;
    const VolumeInfo& info_;
    StoreArchive& archive_;
    const WriteOptions& opt_;
    StoreInfo& out_;
    uint32_t B_ = 32, chunkBricks_ = 16;
    T background_{};
    std::vector<Level> levels_;
    std::vector<format::BrickRecord> records_;
    std::vector<format::ChunkRecord> chunks_;
    bool haveRange_ = false;
    double rangeMin_ = 0, rangeMax_ = 0;
};

/// Working memory of the writer: every level's layer plus one chunk tree
/// (stored at the grid's value width, with ~10% tree overhead).
uint64_t workingBytes(const VolumeInfo& info, uint32_t B) {
    uint64_t bytes = 0;
    const uint32_t L = format::levelCount(info.dims, B);
    for (uint32_t l = 0; l < L; ++l) {
        Dims d = format::levelDims(info.dims, l);
        bytes += d[0] * d[1] * B * bytesOf(info.type);
    }
    const uint64_t gridValueBytes = std::max<uint64_t>(4, bytesOf(info.type));
    const uint64_t chunk = uint64_t(std::min<uint64_t>(kChunkVoxels, info.dims[0])) *
                           std::min<uint64_t>(kChunkVoxels, info.dims[1]) * B * gridValueBytes;
    return bytes + kParallelChunks * (chunk + chunk / 10);
}

openvdb::MetaMap fileMetadata(const VolumeInfo& info, const WriteOptions& opt, uint32_t levels, uint32_t chunkBricks) {
    openvdb::MetaMap m;
    m.insertMeta(format::kFormat, openvdb::StringMetadata(format::kFormatName));
    m.insertMeta(format::kVersion, openvdb::Int32Metadata(int32_t(kStoreFormatVersion)));
    m.insertMeta(format::kSourceFile, openvdb::StringMetadata(info.sourcePath));
    m.insertMeta(format::kSourceFormat, openvdb::StringMetadata(info.sourceFormat));
    m.insertMeta(format::kDims, openvdb::Vec3IMetadata(openvdb::Vec3i(int(info.dims[0]), int(info.dims[1]), int(info.dims[2]))));
    m.insertMeta(format::kSpacing, openvdb::Vec3DMetadata(openvdb::Vec3d(info.spacing[0], info.spacing[1], info.spacing[2])));
    m.insertMeta(format::kOrigin, openvdb::Vec3DMetadata(openvdb::Vec3d(info.origin[0], info.origin[1], info.origin[2])));
    for (int a = 0; a < 3; ++a)
        m.insertMeta(format::kAxis[a], openvdb::Vec3DMetadata(openvdb::Vec3d(info.axes[a][0], info.axes[a][1], info.axes[a][2])));
    m.insertMeta(format::kWorldFrame, openvdb::StringMetadata(info.worldFrame));
    m.insertMeta(format::kValueType, openvdb::StringMetadata(std::string(nameOf(info.type))));
    m.insertMeta(format::kLevels, openvdb::Int32Metadata(int32_t(levels)));
    m.insertMeta(format::kBrickSize, openvdb::Int32Metadata(int32_t(opt.brickSize)));
    m.insertMeta(format::kChunkBricks, openvdb::Int32Metadata(int32_t(chunkBricks)));
    m.insertMeta(format::kBackground, openvdb::DoubleMetadata(opt.background));
    if (opt.emptyThreshold) m.insertMeta(format::kEmptyThreshold, openvdb::DoubleMetadata(*opt.emptyThreshold));
    return m;
}

template <class T>
void writeAll(SlabSource& src, StoreArchive& archive, const WriteOptions& opt, StoreInfo& out) {
    Writer<T> w(src, archive, opt, out);
    archive.begin(fileMetadata(src.info(), opt, uint32_t(out.levels.size()), w.chunkBricks()));
    w.run();

    // The index grid marks the stored level-0 bricks (one voxel per brick) and
    // carries what is known only now: the brick table and the value range.
    auto index = openvdb::MaskGrid::create();
    index->setName(format::kIndexGrid);
    const VolumeInfo& vi = src.info();
    index->setTransform(format::gridTransform(vi.spacing, vi.origin, vi.axes, double(opt.brickSize)));
    auto acc = index->getAccessor();
    format::IndexTableMetadata table;
    table.bricks = std::move(w.records());
    table.chunks = std::move(w.chunks());
    for (const auto& r : table.bricks)
        if (r.key.level == 0) acc.setValueOn(openvdb::Coord(int(r.key.x), int(r.key.y), int(r.key.z)));
    index->insertMeta(format::kIndexTable, table);
    index->insertMeta(format::kValueRange, openvdb::Vec2DMetadata(openvdb::Vec2d(out.valueRange[0], out.valueRange[1])));
    index->insertMeta(format::kNonFinite, openvdb::Int64Metadata(int64_t(out.nonFiniteVoxels)));
    archive.add(index);
    archive.end();
}

}  // namespace

std::string partialPathFor(const std::string& path) {
    const fs::path target(path);
    return (target.parent_path() / ("." + target.filename().string() + ".partial-" + std::to_string(::getpid()))).string();
}

uint64_t physicalMemoryBytes() {
    const long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGE_SIZE);
    return (pages > 0 && pageSize > 0) ? uint64_t(pages) * uint64_t(pageSize) : (uint64_t(4) << 30);
}

WriteSummary writeStore(SlabSource& source, const std::string& path, const WriteOptions& options) {
    format::initialize();
    const VolumeInfo& info = source.info();
    validate(info, info.sourcePath);
    const uint32_t B = options.brickSize;
    if (B != 8 && B != 16 && B != 32 && B != 64)
        throw InputError("", "--brick", "brick size must be 8, 16, 32 or 64 (a whole number of OpenVDB 8^3 leaves), got " +
                                            std::to_string(B));
    if (info.dims[0] > (1u << 30) || info.dims[1] > (1u << 30) || info.dims[2] > (1u << 30))
        throw InputError(info.sourcePath, "dims", "each dimension must be below 2^30 voxels (OpenVDB coordinates)");

    WriteOptions opt = options;
    if (opt.memoryBytes == 0) opt.memoryBytes = physicalMemoryBytes() / 4;
    const uint64_t need = workingBytes(info, B);
    if (need > opt.memoryBytes)
        throw InputError("", "--memory", "converting " + std::to_string(info.dims[0]) + "x" + std::to_string(info.dims[1]) +
                                              "x" + std::to_string(info.dims[2]) + " " + std::string(nameOf(info.type)) +
                                              " with " + std::to_string(B) + "^3 bricks needs " + formatBytes(need) +
                                              " of working memory, but the budget is " + formatBytes(opt.memoryBytes) +
                                              "; raise --memory or use a smaller --brick");

    const fs::path target(path);
    WriteSummary summary;
    StoreInfo& out = summary.info;
    out.dims = info.dims;
    out.type = info.type;
    out.spacing = info.spacing;
    out.origin = info.origin;
    out.axes = info.axes;
    out.worldFrame = info.worldFrame;
    out.brickSize = B;
    out.background = opt.background;
    out.sourcePath = info.sourcePath;
    out.sourceFormat = info.sourceFormat;
    summary.peakBufferBytes = need;
    try {
        AtomicFile file(path);
        StoreArchive archive(file.stream(), file.descriptor(), path);
        switch (info.type) {
        case ValueType::U8: writeAll<uint8_t>(source, archive, opt, out); break;
        case ValueType::I8: writeAll<int8_t>(source, archive, opt, out); break;
        case ValueType::U16: writeAll<uint16_t>(source, archive, opt, out); break;
        case ValueType::I16: writeAll<int16_t>(source, archive, opt, out); break;
        case ValueType::U32: writeAll<uint32_t>(source, archive, opt, out); break;
        case ValueType::I32: writeAll<int32_t>(source, archive, opt, out); break;
        case ValueType::F32: writeAll<float>(source, archive, opt, out); break;
        case ValueType::F64: writeAll<double>(source, archive, opt, out); break;
        }
        file.commit();
    } catch (const std::ios_base::failure& e) {
        throw IoError("writing " + path + " failed: " + std::strerror(errno));
    }
    out.fileBytes = fs::file_size(target);
    return summary;
}

}  // namespace svi::sparse
