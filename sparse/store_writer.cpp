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
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <type_traits>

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
    StoreArchive(std::ostream& os, std::string path) : os_(os), path_(std::move(path)) {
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
        std::ifstream in(path_, std::ios::binary);
        in.seekg(std::streamoff(offset));
        std::vector<char> buf(1 << 20);
        uint32_t crc = format::checksum(nullptr, 0);
        while (bytes > 0 && in) {
            const auto n = std::min<uint64_t>(bytes, buf.size());
            in.read(buf.data(), std::streamsize(n));
            crc = format::checksumAppend(crc, buf.data(), size_t(in.gcount()));
            bytes -= uint64_t(in.gcount());
        }
        if (bytes != 0) throw IoError("cannot read back " + path_ + " to checksum it");
        return crc;
    }

    std::ostream& os_;
    std::string path_;
    openvdb::io::StreamMetadata::Ptr streamMeta_;
    std::streampos countPos_{};
    int32_t count_ = 0;
};

openvdb::math::Transform::Ptr levelTransform(const VolumeInfo& info, uint32_t level) {
    const double s = double(1u << level);
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    for (int a = 0; a < 3; ++a) {
        m[a][a] = info.spacing[a] * s;
        m[3][a] = info.origin[a] + info.spacing[a] * (s - 1) / 2;
    }
    return openvdb::math::Transform::createLinearTransform(m);
}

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
        brick_.resize(size_t(B_) * B_ * B_);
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

    /// Cuts the completed layer bz of level l into bricks and writes them as
    /// chunk grids of chunkBricks_ x chunkBricks_ bricks.
    void emitLayer(uint32_t l, uint32_t bz) {
        const LevelInfo& li = out_.levels[l];
        for (uint32_t cy = 0; cy * chunkBricks_ < li.bricks[1]; ++cy)
            for (uint32_t cx = 0; cx * chunkBricks_ < li.bricks[0]; ++cx) {
                typename GridT::Ptr grid;
                for (uint32_t by = cy * chunkBricks_; by < std::min(li.bricks[1], (cy + 1) * chunkBricks_); ++by)
                    for (uint32_t bx = cx * chunkBricks_; bx < std::min(li.bricks[0], (cx + 1) * chunkBricks_); ++bx)
                        if (extractBrick(l, bx, by, bz)) {
                            if (!grid) grid = newChunkGrid(l, cx, cy, bz);
                            insertBrick(*grid, l, bx, by, bz);
                        }
                if (grid) {
                    format::ChunkRecord rec = archive_.add(grid);
                    rec.level = l;
                    rec.cx = cx;
                    rec.cy = cy;
                    rec.cz = bz;
                    chunks_.push_back(rec);
                }
            }
    }

    /// Copies brick (bx,by,bz) of level l into brick_ (background outside the
    /// volume); returns whether it is stored, and if so records its stats.
    bool extractBrick(uint32_t l, uint32_t bx, uint32_t by, uint32_t bz) {
        const Level& lv = levels_[l];
        const uint64_t nx = lv.dims[0], ny = lv.dims[1];
        std::fill(brick_.begin(), brick_.end(), background_);
        insideCount_ = 0;
        T lo = std::numeric_limits<T>::max(), hi = std::numeric_limits<T>::lowest();
        bool allBackground = true;
        for (uint32_t k = 0; k < B_; ++k) {
            const uint64_t z = uint64_t(bz) * B_ + k;
            if (z >= lv.dims[2]) break;
            for (uint32_t j = 0; j < B_; ++j) {
                const uint64_t y = uint64_t(by) * B_ + j;
                if (y >= ny) break;
                const uint64_t x0 = uint64_t(bx) * B_;
                const uint64_t n = std::min<uint64_t>(B_, nx - x0);
                const T* row = lv.layer.data() + ((z % B_) * ny + y) * nx + x0;
                T* dst = brick_.data() + (size_t(k) * B_ + j) * B_;
                for (uint64_t i = 0; i < n; ++i) {
                    const T v = row[i];
                    dst[i] = v;
                    lo = std::min(lo, v);
                    hi = std::max(hi, v);
                    allBackground &= (v == background_);
                }
                insideCount_ += n;
            }
        }
        if (allBackground || (opt_.emptyThreshold && double(hi) <= *opt_.emptyThreshold)) return false;

        format::BrickRecord rec;
        rec.key = BrickKey{l, bx, by, bz};
        rec.stats.min = double(lo);
        rec.stats.max = double(hi);
        rec.stats.checksum = format::checksum(brick_.data(), brick_.size() * sizeof(T));
        const double span = rec.stats.max - rec.stats.min;
        for (uint32_t k = 0; k < B_; ++k)
            for (uint32_t j = 0; j < B_; ++j)
                for (uint32_t i = 0; i < B_; ++i) {
                    if (!inside(l, bx * B_ + i, by * B_ + j, bz * B_ + k)) continue;
                    const double v = double(brick_[(size_t(k) * B_ + j) * B_ + i]);
                    int bin = span > 0 ? int((v - rec.stats.min) / span * kHistogramBins) : 0;
                    rec.stats.histogram[std::clamp(bin, 0, kHistogramBins - 1)]++;
                }
        records_.push_back(rec);
        LevelInfo& li = out_.levels[l];
        li.storedBricks++;
        li.storedBytes += brick_.size() * sizeof(T);
        return true;
    }

    bool inside(uint32_t l, uint64_t x, uint64_t y, uint64_t z) const {
        const Dims& d = levels_[l].dims;
        return x < d[0] && y < d[1] && z < d[2];
    }

    typename GridT::Ptr newChunkGrid(uint32_t l, uint32_t cx, uint32_t cy, uint32_t cz) {
        auto grid = GridT::create(GridValue(background_));
        grid->setName(format::chunkGridName(l, cx, cy, cz));
        grid->setTransform(levelTransform(info_, l));
        grid->insertMeta("svi:level", openvdb::Int32Metadata(int32_t(l)));
        if constexpr (std::is_floating_point_v<T>) grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        return grid;
    }

    /// Writes brick_ into the chunk grid leaf by leaf (a brick is a whole
    /// number of 8^3 leaves), activating only voxels inside the volume.
    void insertBrick(GridT& grid, uint32_t l, uint32_t bx, uint32_t by, uint32_t bz) {
        using LeafT = typename GridT::TreeType::LeafNodeType;
        constexpr uint32_t D = LeafT::DIM;
        auto& tree = grid.tree();
        for (uint32_t lz = 0; lz < B_; lz += D)
            for (uint32_t ly = 0; ly < B_; ly += D)
                for (uint32_t lx = 0; lx < B_; lx += D) {
                    const openvdb::Coord origin(int(bx * B_ + lx), int(by * B_ + ly), int(bz * B_ + lz));
                    if (!inside(l, origin.x(), origin.y(), origin.z())) continue;
                    LeafT* leaf = tree.touchLeaf(origin);
                    for (uint32_t i = 0; i < D; ++i)
                        for (uint32_t j = 0; j < D; ++j)
                            for (uint32_t k = 0; k < D; ++k) {
                                const uint32_t x = lx + i, y = ly + j, z = lz + k;
                                if (!inside(l, bx * B_ + x, by * B_ + y, bz * B_ + z)) continue;
                                leaf->setValueOn(LeafT::coordToOffset(origin.offsetBy(int(i), int(j), int(k))),
                                                 GridValue(brick_[(size_t(z) * B_ + y) * B_ + x]));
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
    std::vector<T> brick_;
    uint64_t insideCount_ = 0;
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
    return bytes + chunk + chunk / 10;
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
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    for (int a = 0; a < 3; ++a) {
        m[a][a] = src.info().spacing[a] * opt.brickSize;
        m[3][a] = src.info().origin[a] + src.info().spacing[a] * (opt.brickSize - 1) / 2.0;
    }
    index->setTransform(openvdb::math::Transform::createLinearTransform(m));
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
    const std::string tmp = partialPathFor(path);
    WriteSummary summary;
    StoreInfo& out = summary.info;
    out.dims = info.dims;
    out.type = info.type;
    out.spacing = info.spacing;
    out.origin = info.origin;
    out.brickSize = B;
    out.background = opt.background;
    out.sourcePath = info.sourcePath;
    out.sourceFormat = info.sourceFormat;
    summary.peakBufferBytes = need;
    try {
        std::ofstream os(tmp, std::ios::binary | std::ios::trunc);
        if (!os) throw IoError("cannot create " + tmp + ": " + std::strerror(errno));
        os.exceptions(std::ios::badbit | std::ios::failbit);
        StoreArchive archive(os, tmp);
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
        os.flush();
        os.close();
        fs::rename(tmp, target);
    } catch (const std::ios_base::failure& e) {
        std::error_code ec;
        fs::remove(tmp, ec);
        throw IoError("writing " + path + " failed: " + std::strerror(errno));
    } catch (...) {
        std::error_code ec;
        fs::remove(tmp, ec);
        throw;
    }
    out.fileBytes = fs::file_size(target);
    return summary;
}

}  // namespace svi::sparse
