// The streaming store writer. One pass over the source, front to back, as a
// three-stage pipeline so that both the cores and the disk stay busy:
//
//   1 (in order)  source slices -> level 0 layer buffer (brickSize slices)
//                   |  every 2 slices: 2x2x2 box filter -> level 1 layer -> ...
//                   '- when a layer is full: hand it to its tiles (no copy; the
//                      level goes on in a pooled buffer)
//   2 (parallel)  per tile: gather bricks, drop empty ones, statistics, encode
//                 each leaf (sparse/blosc_leaf.h), serialize the chunk grid
//   3 (in order)  append the serialized grids to the file, in tile order
//
// Each level holds one layer of brickSize slices, so the working set is about
// 4/3 * dims.x * dims.y * brickSize voxels, plus the tiles in flight (their
// layers, encoded leaves and serialized grid); workingSet() counts both, and
// the number of tiles in flight shrinks to fit --memory. The file's bytes do
// not depend on that number or on thread timing: stage 3 writes in stage 1's
// order.
#include <openvdb/io/Archive.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/openvdb.h>
#include <tbb/info.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <type_traits>

#include "sparse/atomic_file.h"
#include "sparse/blosc_leaf.h"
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

/// Serialized bytes of a chunk grid's root and internal nodes (masks and
/// tile values) at most; the leaves come on top.
constexpr size_t kUpperNodeBytes = size_t(1) << 20;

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

/// An output buffer over a string reserved up front, so that a serialized
/// grid grows in place rather than by doubling (which would hold the old and
/// the new copy at once, past what workingSet counts). Only tellp is
/// seekable, which is all OpenVDB's writers ask.
class ReservedBuffer : public std::streambuf {
public:
    /// `storage`: a string to write into (its capacity is kept), cleared first.
    ReservedBuffer(size_t reserve, std::string storage) : s_(std::move(storage)) {
        s_.clear();
        s_.reserve(reserve);
    }
    std::string take() { return std::move(s_); }

protected:
    int_type overflow(int_type c) override {
        if (!traits_type::eq_int_type(c, traits_type::eof())) s_.push_back(traits_type::to_char_type(c));
        return traits_type::not_eof(c);
    }
    std::streamsize xsputn(const char* p, std::streamsize n) override {
        s_.append(p, size_t(n));
        return n;
    }
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override {
        if (off == 0 && dir == std::ios_base::cur && (which & std::ios_base::out)) return pos_type(off_type(s_.size()));
        return pos_type(off_type(-1));
    }

private:
    std::string s_;
};

/// A grid serialized as io::Archive::writeGrid would write it after its
/// descriptor: metadata, transform, topology, then the leaf buffers.
struct SerializedGrid {
    openvdb::io::GridDescriptor descriptor;
    std::string body;
    uint64_t blockOffset = 0;  // where the buffers start within body
    uint32_t crc = 0;          // of body: the chunk record's checksum
};

/// Writes an OpenVDB file grid by grid. io::Archive::write wants all grids at
/// once and serializes them on one thread; here each grid is serialized to
/// memory on any thread (serialize), with the same OpenVDB calls writeGrid
/// makes, and appended in order with its descriptor (append). The bytes are
/// those Archive::write would produce.
class StoreArchive : public openvdb::io::Archive {
public:
    explicit StoreArchive(std::ostream& os) : os_(os) {
        // Blosc, which the leaf encoder writes (sparse/blosc_leaf.h). No
        // COMPRESS_ACTIVE_MASK: nearly every leaf of a brick is wholly active,
        // and inactive values are the background, which Blosc compresses
        // away by itself.
        if (!hasBloscCompression())
            throw IoError("this OpenVDB was built without Blosc, which the store writer needs");
        setCompression(openvdb::io::COMPRESS_BLOSC);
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
        // OpenVDB keeps a stream's format version, compression and metadata
        // in its iword/pword slots; serialize() starts each grid's stream
        // from a copy of the file's.
        prototype_.copyfmt(os_);
    }

    /// Thread-safe: reads only the archive's settings and the prototype.
    /// `reserve`: the bytes the body is expected to stay within.
    /// `writeBuffers`: writes the leaf buffers in the tree's leaf order, in
    /// place of grid->writeBuffers (which needs leaves with values).
    using BufferWriter = std::function<void(std::ostream&)>;
    /// `storage`: a string whose memory the body reuses.
    SerializedGrid serialize(const openvdb::GridBase::ConstPtr& grid, size_t reserve = 0,
                             const BufferWriter& writeBuffers = {}, std::string storage = {}) const {
        SerializedGrid out{openvdb::io::GridDescriptor(grid->getName(), grid->type(), grid->saveFloatAsHalf()), {}, 0, 0};
        ReservedBuffer buffer(reserve, std::move(storage));
        std::ostream body(&buffer);
        body.copyfmt(prototype_);
        auto meta = std::make_shared<openvdb::io::StreamMetadata>(*streamMeta_);
        meta->setHalfFloat(grid->saveFloatAsHalf());
        meta->gridMetadata() = static_cast<const openvdb::MetaMap&>(*grid);
        openvdb::io::setStreamMetadataPtr(body, meta, /*transfer=*/false);
        setGridCompression(body, *grid);
        grid->writeMeta(body);
        grid->writeTransform(body);
        grid->writeTopology(body);
        out.blockOffset = uint64_t(body.tellp());
        if (writeBuffers) writeBuffers(body);
        else grid->writeBuffers(body);
        out.body = buffer.take();
        out.crc = format::checksum(out.body.data(), out.body.size());
        return out;
    }

    /// Writes a serialized grid with its descriptor; returns where its body
    /// lies in the file and the body's CRC.
    format::ChunkRecord append(SerializedGrid& g) {
        g.descriptor.writeHeader(os_);
        const int64_t gridPos = int64_t(os_.tellp()) + 3 * int64_t(sizeof(int64_t));  // after the three positions
        g.descriptor.setGridPos(gridPos);
        g.descriptor.setBlockPos(gridPos + int64_t(g.blockOffset));
        g.descriptor.setEndPos(gridPos + int64_t(g.body.size()));
        g.descriptor.writeStreamPos(os_);
        os_.write(g.body.data(), std::streamsize(g.body.size()));
        ++count_;
        format::ChunkRecord rec;
        rec.offset = uint64_t(gridPos);
        rec.bytes = g.body.size();
        rec.crc = g.crc;
        return rec;
    }

    /// `reserve`: as for serialize (a grid with a large metadata value, the
    /// index table, otherwise grows its body by doubling).
    format::ChunkRecord add(const openvdb::GridBase::ConstPtr& grid, size_t reserve = 0) {
        SerializedGrid g = serialize(grid, reserve);
        return append(g);
    }

    void end() {
        auto endPos = os_.tellp();
        os_.seekp(countPos_);
        os_.write(reinterpret_cast<const char*>(&count_), sizeof count_);
        os_.seekp(endPos);
    }

private:
    std::ostream& os_;
    std::ostringstream prototype_;
    openvdb::io::StreamMetadata::Ptr streamMeta_;
    std::streampos countPos_{};
    int32_t count_ = 0;
};

/// Histogram bin of an integer voxel: floor((v - min) * 32 / span), exactly.
/// That is what the floating-point formula (v - min) / span * 32 gives too
/// (for spans below 2^32 the quotient is never within rounding of a bin
/// edge), so integer and float stores bin by one rule. A multiply estimates
/// the bin; the bin edges correct it.
class IntegerBins {
public:
    IntegerBins(int64_t lo, int64_t hi) : lo_(lo), span_(uint64_t(hi - lo)) {
        for (int i = 0; i <= kHistogramBins; ++i) edge_[i] = (uint64_t(i) * span_ + kHistogramBins - 1) / kHistogramBins;
        scale_ = span_ > 0 ? double(kHistogramBins) / double(span_) : 0.0;
    }
    int operator()(int64_t v) const {
        if (span_ == 0) return 0;
        const uint64_t d = uint64_t(v - lo_);
        int b = std::min(int(double(d) * scale_), kHistogramBins - 1);
        while (b < kHistogramBins - 1 && d >= edge_[b + 1]) ++b;
        while (b > 0 && d < edge_[b]) --b;
        return b;
    }

private:
    int64_t lo_;
    uint64_t span_;
    double scale_ = 0;
    std::array<uint64_t, kHistogramBins + 1> edge_{};
};

/// Asks for [p, p + bytes) to be backed by transparent huge pages; called on
/// a fresh buffer before it is first touched. Each first touch of a 4 KiB
/// page is a fault, and in a virtual machine a fault costs microseconds:
/// the writer's working set (hundreds of MiB, filled once) spent a tenth of
/// a large conversion in them. With 2 MiB pages they are 512 times fewer.
/// Advice only: without THP (or with it set to "never") nothing changes.
void adviseHugePages(const void* p, size_t bytes) {
    constexpr uintptr_t kHuge = uintptr_t(2) << 20;
    const uintptr_t page = uintptr_t(::sysconf(_SC_PAGESIZE));
    const uintptr_t begin = (uintptr_t(p) + page - 1) & ~(page - 1), end = (uintptr_t(p) + bytes) & ~(page - 1);
    if (end >= begin + kHuge) ::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
}

/// Buffers handed back and forth between tiles, so that their memory is
/// reused: a fresh tile-sized buffer is a fresh mapping, and the kernel's
/// zeroing of its pages cost a fifth of a conversion's time. At most as many
/// buffers as tiles in flight use at once are kept. take(n) gives a string
/// cleared with room for n bytes, or a vector of n elements (their values
/// left from the last use).
template <class Buffer> class BufferPool {
public:
    Buffer take(size_t n) {
        Buffer s;
        {
            // One that is large enough if there is one: growing a buffer is
            // a fresh mapping again (strings of two sizes share this pool).
            std::lock_guard lock(mutex_);
            auto it = std::find_if(free_.begin(), free_.end(), [n](const Buffer& b) { return b.capacity() >= n; });
            if (it == free_.end() && !free_.empty()) it = free_.end() - 1;
            if (it != free_.end()) {
                s = std::move(*it);
                free_.erase(it);
            }
        }
        if constexpr (std::is_same_v<Buffer, std::string>) s.clear();
        if (s.capacity() < n) {
            s.reserve(n);
            adviseHugePages(s.data(), s.capacity() * sizeof(s[0]));
        }
        if constexpr (!std::is_same_v<Buffer, std::string>) s.resize(n);
        return s;
    }
    void give(Buffer&& s) {
        std::lock_guard lock(mutex_);
        free_.push_back(std::move(s));
    }

private:
    std::mutex mutex_;
    std::vector<Buffer> free_;
};

template <class T>
class Writer {
public:
    using GridT = typename GridFor<T>::type;
    using GridValue = typename GridT::ValueType;
    using LeafT = typename GridT::TreeType::LeafNodeType;

    Writer(SlabSource& src, AtomicFile& file, StoreArchive& archive, const WriteOptions& opt, StoreInfo& out,
           size_t tilesInFlight)
        : src_(src), info_(src.info()), file_(file), archive_(archive), opt_(opt), out_(out), tilesInFlight_(tilesInFlight) {
        B_ = opt.brickSize;
        chunkBricks_ = std::max<uint32_t>(1, kChunkVoxels / B_);
        background_ = T(opt.background);
        const uint32_t L = format::levelCount(info_.dims, B_);
        levels_.resize(L);
        for (uint32_t l = 0; l < L; ++l) {
            Level& lv = levels_[l];
            lv.dims = format::levelDims(info_.dims, l);
            lv.layer = takeLayer(l);
            LevelInfo li;
            li.dims = lv.dims;
            for (int a = 0; a < 3; ++a) li.bricks[a] = uint32_t((lv.dims[a] + B_ - 1) / B_);
            li.totalBricks = uint64_t(li.bricks[0]) * li.bricks[1] * li.bricks[2];
            out_.levels.push_back(li);
        }
    }

    uint32_t chunkBricks() const { return chunkBricks_; }

    void run() {
        using TilePtr = std::shared_ptr<Tile>;
        tbb::parallel_pipeline(
            tilesInFlight_,
            tbb::make_filter<void, TilePtr>(tbb::filter_mode::serial_in_order,
                                            [this](tbb::flow_control& fc) { return nextTile(fc); }) &
                tbb::make_filter<TilePtr, TilePtr>(tbb::filter_mode::parallel,
                                                   [this](TilePtr t) { buildTile(*t); return t; }) &
                tbb::make_filter<TilePtr, void>(tbb::filter_mode::serial_in_order, [this](TilePtr t) { writeTile(*t); }));
        out_.valueRange = {haveRange_ ? rangeMin_ : 0.0, haveRange_ ? rangeMax_ : 0.0};
    }

    std::vector<format::BrickRecord>& records() { return records_; }
    std::vector<format::ChunkRecord>& chunks() { return chunks_; }

private:
    /// brickSize slices of a level; slice z lives at z % brickSize. A full
    /// layer is handed to its tiles as it is (no copy), and the level goes on
    /// in another buffer; buffers come back to the level's pool when the last
    /// tile is done with them.
    using Layer = std::shared_ptr<std::vector<T>>;

    struct Level {
        Dims dims;
        std::vector<std::unique_ptr<std::vector<T>>> pool;  // guarded by poolMutex_; outlives `layer`
        Layer layer;
    };

    Layer takeLayer(uint32_t l) {
        std::unique_ptr<std::vector<T>> buffer;
        {
            std::lock_guard lock(poolMutex_);
            auto& pool = levels_[l].pool;
            if (!pool.empty()) {
                buffer = std::move(pool.back());
                pool.pop_back();
            }
        }
        if (!buffer) {
            const Dims& d = levels_[l].dims;
            buffer = std::make_unique<std::vector<T>>();
            buffer->reserve(d[0] * d[1] * B_);
            adviseHugePages(buffer->data(), buffer->capacity() * sizeof(T));
            buffer->assign(d[0] * d[1] * B_, background_);
        }
        return Layer(buffer.release(), [this, l](std::vector<T>* v) {
            std::lock_guard lock(poolMutex_);
            levels_[l].pool.emplace_back(v);
        });
    }

    /// One tile of a completed layer: up to chunkBricks_^2 bricks, read from
    /// the layer and built into a serialized chunk grid and the records of
    /// its stored bricks (stage 2), then written (stage 3).
    struct Tile {
        uint32_t level = 0, bz = 0, cx = 0, cy = 0;
        Layer layer;
        std::vector<format::BrickRecord> records;
        std::optional<SerializedGrid> grid;
    };

    /// The encoded values of a tile's leaves (stage 2), found by leaf origin
    /// when the grid's buffers are written in the tree's order.
    struct LeafBytes {
        std::string bytes;
        std::vector<uint64_t> offset;  // per leaf slot, into bytes; kNone when the leaf is not stored
        static constexpr uint64_t kNone = ~uint64_t(0);
    };

    // ---- stage 1: slices into the pyramid, completed layers into tiles ----

    std::shared_ptr<Tile> nextTile(tbb::flow_control& fc) {
        const Dims& d = info_.dims;
        while (pending_.empty()) {
            if (nextSlice_ == d[2]) {
                fc.stop();
                return nullptr;
            }
            readSlice(nextSlice_++);
        }
        auto t = std::move(pending_.front());
        pending_.pop_front();
        return t;
    }

    void readSlice(uint64_t z) {
        const Dims& d = info_.dims;
        const uint64_t sliceVoxels = d[0] * d[1];
        T* slot = levels_[0].layer->data() + (z % B_) * sliceVoxels;
        src_.readSlices(1, std::span<std::byte>(reinterpret_cast<std::byte*>(slot), sliceVoxels * sizeof(T)));
        if constexpr (std::is_floating_point_v<T>) sanitize(slot, sliceVoxels);
        accumulateRange(slot, sliceVoxels);
        sliceArrived(0, z);
        if (opt_.progress) opt_.progress(z + 1, d[2]);
    }

    void sanitize(T* v, uint64_t n) {
        for (uint64_t i = 0; i < n; ++i)
            if (!std::isfinite(v[i])) { v[i] = background_; ++out_.nonFiniteVoxels; }
    }

    /// Widens [lo, hi] to cover v[0, n). Local accumulators and no early
    /// exit, unlike std::minmax_element, so that the loop vectorizes.
    static void widenRange(const T* v, uint64_t n, T& lo, T& hi) {
        T l = lo, h = hi;
        for (uint64_t i = 0; i < n; ++i) {
            const T x = v[i];
            l = x < l ? x : l;
            h = x > h ? x : h;
        }
        lo = l;
        hi = h;
    }

    void accumulateRange(const T* v, uint64_t n) {
        T lo = v[0], hi = v[0];
        widenRange(v, n, lo, hi);
        if (!haveRange_) { rangeMin_ = double(lo); rangeMax_ = double(hi); haveRange_ = true; }
        rangeMin_ = std::min(rangeMin_, double(lo));
        rangeMax_ = std::max(rangeMax_, double(hi));
    }

    /// Slice z of level l is in its layer buffer: pass it up the pyramid and
    /// hand the layer to its tiles when it is complete.
    void sliceArrived(uint32_t l, uint64_t z) {
        Level& lv = levels_[l];
        if (l + 1 < levels_.size()) {
            // The 2x box filter pairs slices (2k, 2k+1); an odd last slice pairs
            // with itself (edge clamp). Both lie in one layer since B_ is even.
            const bool last = (z + 1 == lv.dims[2]);
            if (z % 2 == 1 || last) downsample(l, z - (z % 2), z);
        }
        if (z % B_ == B_ - 1 || z + 1 == lv.dims[2]) cutLayer(l, uint32_t(z / B_));
    }

    /// Sum type of 8 voxels: exact, and narrow enough to vectorize.
    using Sum = std::conditional_t<std::is_floating_point_v<T>, double,
                                   std::conditional_t<(sizeof(T) <= 2), int32_t, int64_t>>;

    void downsample(uint32_t l, uint64_t z0, uint64_t z1) {
        const Level& src = levels_[l];
        Level& dst = levels_[l + 1];
        const uint64_t sx = src.dims[0], sy = src.dims[1], dx = dst.dims[0];
        const uint64_t dz = z0 / 2;
        const T* a = src.layer->data() + (z0 % B_) * sx * sy;
        const T* b = src.layer->data() + (z1 % B_) * sx * sy;
        T* out = dst.layer->data() + (dz % B_) * dx * dst.dims[1];
        const uint64_t pairs = sx / 2;  // output voxels with two inputs along x; an odd last one pairs with itself
        for (uint64_t j = 0; j < dst.dims[1]; ++j) {
            const uint64_t j0 = 2 * j, j1 = std::min(2 * j + 1, sy - 1);
            const T *a0 = a + j0 * sx, *a1 = a + j1 * sx, *b0 = b + j0 * sx, *b1 = b + j1 * sx;
            T* o = out + j * dx;
            for (uint64_t i = 0; i < pairs; ++i)
                o[i] = average8(Sum(a0[2 * i]) + a0[2 * i + 1] + a1[2 * i] + a1[2 * i + 1] + b0[2 * i] + b0[2 * i + 1] +
                                b1[2 * i] + b1[2 * i + 1]);
            if (pairs < dx) {
                const uint64_t i = sx - 1;
                o[pairs] = average8(Sum(a0[i]) + a0[i] + a1[i] + a1[i] + b0[i] + b0[i] + b1[i] + b1[i]);
            }
        }
        sliceArrived(l + 1, dz);
    }

    /// Mean of 8 voxels from their exact sum; integers round half away from
    /// zero, which keeps the mean in T's range.
    static T average8(Sum sum) {
        if constexpr (std::is_floating_point_v<T>) return T(sum / 8.0);
        else return T(sum >= 0 ? (sum + 4) / 8 : -((-sum + 4) / 8));
    }

    /// Hands the completed layer bz of level l to its tiles of chunkBricks_ x
    /// chunkBricks_ bricks, queued in tile order, and gives the level a fresh
    /// buffer.
    void cutLayer(uint32_t l, uint32_t bz) {
        const LevelInfo& li = out_.levels[l];
        Layer full = std::move(levels_[l].layer);
        for (uint32_t cy = 0; cy * chunkBricks_ < li.bricks[1]; ++cy)
            for (uint32_t cx = 0; cx * chunkBricks_ < li.bricks[0]; ++cx) {
                auto t = std::make_shared<Tile>();
                *t = Tile{l, bz, cx, cy, full, {}, std::nullopt};
                pending_.push_back(std::move(t));
            }
        full.reset();
        if (bz + 1 < li.bricks[2]) levels_[l].layer = takeLayer(l);
    }

    // ---- stage 2: a tile's bricks into records and a serialized chunk grid ----

    size_t brickVoxels() const { return size_t(B_) * B_ * B_; }

    void buildTile(Tile& t) const {
        const LevelInfo& li = out_.levels[t.level];
        const uint32_t bx0 = t.cx * chunkBricks_, bx1 = std::min(li.bricks[0], (t.cx + 1) * chunkBricks_);
        const uint32_t by0 = t.cy * chunkBricks_, by1 = std::min(li.bricks[1], (t.cy + 1) * chunkBricks_);
        std::vector<T> bricks = brickRows_.take(size_t(bx1 - bx0) * brickVoxels());  // every voxel written by the gather
        const uint32_t leavesPerBrick = (B_ / LeafT::DIM) * (B_ / LeafT::DIM) * (B_ / LeafT::DIM);
        LeafBytes leaves;
        leaves.offset.assign(size_t(bx1 - bx0) * (by1 - by0) * leavesPerBrick, LeafBytes::kNone);
        // Reserved for every leaf, touched only as leaves are stored: growing
        // by doubling would hold two copies at once.
        leaves.bytes = buffers_.take(leaves.offset.size() * format::BloscLeafEncoder::bound(LeafT::SIZE * sizeof(GridValue)));
        format::BloscLeafEncoder encoder;
        typename GridT::Ptr grid;
        for (uint32_t by = by0; by < by1; ++by) {
            gatherBrickRow(t.level, by, t.bz, bx0, bx1, *t.layer, bricks.data());
            for (uint32_t bx = bx0; bx < bx1; ++bx) {
                const BrickKey key{t.level, bx, by, t.bz};
                const T* brick = bricks.data() + size_t(bx - bx0) * brickVoxels();
                auto rec = brickRecord(key, brick);
                if (!rec) continue;
                if (!grid) grid = newChunkGrid(t.level, t.cx, t.cy, t.bz);
                const size_t firstSlot = (size_t(by - by0) * (bx1 - bx0) + (bx - bx0)) * leavesPerBrick;
                insertBrick(*grid, key, brick, encoder, leaves, firstSlot);
                t.records.push_back(*rec);
            }
        }
        t.layer.reset();
        brickRows_.give(std::move(bricks));
        if (!grid) {
            buffers_.give(std::move(leaves.bytes));
            return;
        }
        // Leaf slots by origin: brick within the tile, then leaf within the brick.
        auto slotOf = [&](const openvdb::Coord& o) {
            const uint32_t x = uint32_t(o.x()), y = uint32_t(o.y()), z = uint32_t(o.z());
            const uint32_t L = B_ / LeafT::DIM;
            const size_t brickSlot = size_t(y / B_ - by0) * (bx1 - bx0) + (x / B_ - bx0);
            return brickSlot * leavesPerBrick + ((z % B_) / LeafT::DIM * L + (y % B_) / LeafT::DIM) * L + (x % B_) / LeafT::DIM;
        };
        auto writeBuffers = [&](std::ostream& os) {
            for (auto leaf = grid->tree().cbeginLeaf(); leaf; ++leaf) {
                leaf->getValueMask().save(os);  // LeafNode::writeBuffers: the mask, then the values
                const uint64_t at = leaves.offset.at(slotOf(leaf->origin()));
                if (at == LeafBytes::kNone) throw std::logic_error("store writer: a leaf without encoded values");
                os.write(leaves.bytes.data() + at, std::streamsize(encodedLeafBytes(leaves, at)));
            }
        };
        const size_t bound = serializedBound(t.records.size());
        t.grid = archive_.serialize(grid, bound, writeBuffers, buffers_.take(bound));
        buffers_.give(std::move(leaves.bytes));
    }

    /// Bytes of the encoded leaf at `at`: the metadata byte, the Int64 size
    /// (negative: raw values follow) and the frame.
    static size_t encodedLeafBytes(const LeafBytes& leaves, uint64_t at) {
        int64_t size;
        std::memcpy(&size, leaves.bytes.data() + at + 1, 8);
        return 1 + 8 + size_t(size < 0 ? -size : size);
    }

    /// Voxels of a brick that lie inside its level: [0, n) along each axis.
    std::array<uint32_t, 3> insideExtent(const BrickKey& k) const {
        const Dims& d = levels_[k.level].dims;
        const uint64_t o[3] = {uint64_t(k.x) * B_, uint64_t(k.y) * B_, uint64_t(k.z) * B_};
        std::array<uint32_t, 3> n;
        for (int a = 0; a < 3; ++a) n[a] = uint32_t(std::min<uint64_t>(B_, d[a] - o[a]));
        return n;
    }

    /// Copies the bricks [bx0, bx1) x by x bz out of their layer, one after
    /// the other, background outside the volume. The layer is read row by
    /// row across all of them, in runs of (bx1 - bx0) * brickSize voxels: brick
    /// by brick, the reads would be brickSize-voxel pieces a row apart, which
    /// leave most of each cache line unused and defeat the prefetcher.
    void gatherBrickRow(uint32_t l, uint32_t by, uint32_t bz, uint32_t bx0, uint32_t bx1, const std::vector<T>& layer,
                        T* out) const {
        const Dims& d = levels_[l].dims;
        const uint64_t nx = d[0], ny = d[1];
        const auto n = insideExtent({l, bx1 - 1, by, bz});  // the last brick may be cut along x
        const uint32_t fullBricks = n[0] < B_ ? bx1 - bx0 - 1 : bx1 - bx0;
        if (n[0] < B_ || n[1] < B_ || n[2] < B_) std::fill(out, out + size_t(bx1 - bx0) * brickVoxels(), background_);
        // Rows are short (8 to 64 values): a copy of a size known at compile
        // time is a few vector moves, where a memcpy call per row would cost
        // more than its bytes.
        auto rows = [&](auto bytes) {
            for (uint32_t k = 0; k < n[2]; ++k)
                for (uint32_t j = 0; j < n[1]; ++j) {
                    const uint64_t z = uint64_t(bz) * B_ + k, y = uint64_t(by) * B_ + j;
                    const T* src = layer.data() + ((z % B_) * ny + y) * nx + uint64_t(bx0) * B_;
                    T* dst = out + (size_t(k) * B_ + j) * B_;
                    for (uint32_t b = 0; b < fullBricks; ++b) std::memcpy(dst + b * brickVoxels(), src + b * B_, bytes);
                    if (fullBricks < bx1 - bx0)
                        std::memcpy(dst + fullBricks * brickVoxels(), src + fullBricks * B_, n[0] * sizeof(T));
                }
        };
        switch (B_ * sizeof(T)) {
        case 8: rows(std::integral_constant<size_t, 8>{}); break;
        case 16: rows(std::integral_constant<size_t, 16>{}); break;
        case 32: rows(std::integral_constant<size_t, 32>{}); break;
        case 64: rows(std::integral_constant<size_t, 64>{}); break;
        case 128: rows(std::integral_constant<size_t, 128>{}); break;
        case 256: rows(std::integral_constant<size_t, 256>{}); break;
        default: rows(size_t(B_ * sizeof(T))); break;
        }
    }

    /// Calls f(row, length) for each row of the brick's voxels inside the
    /// volume; once, for the whole brick, when it lies wholly inside (most
    /// do), so that f's loop runs long and its set-up is paid once.
    template <class F> void forEachInsideRow(const BrickKey& key, const T* brick, F&& f) const {
        const auto n = insideExtent(key);
        if (n[0] == B_ && n[1] == B_ && n[2] == B_) return f(brick, uint32_t(brickVoxels()));
        for (uint32_t k = 0; k < n[2]; ++k)
            for (uint32_t j = 0; j < n[1]; ++j) f(brick + (size_t(k) * B_ + j) * B_, n[0]);
    }

    /// The record of a brick (background outside the volume), or nothing when
    /// the brick is not stored.
    std::optional<format::BrickRecord> brickRecord(const BrickKey& key, const T* brick) const {
        T lo = std::numeric_limits<T>::max(), hi = std::numeric_limits<T>::lowest();
        forEachInsideRow(key, brick, [&](const T* row, uint32_t n) { widenRange(row, n, lo, hi); });
        const bool allBackground = lo == background_ && hi == background_;  // every voxel equals the background
        if (allBackground || (opt_.emptyThreshold && double(hi) <= *opt_.emptyThreshold)) return std::nullopt;

        format::BrickRecord rec;
        rec.key = key;
        rec.stats.min = double(lo);
        rec.stats.max = double(hi);
        rec.stats.checksum = format::checksum(brick, brickVoxels() * sizeof(T));
        rec.stats.histogram = histogram(key, brick, lo, hi);
        return rec;
    }

    /// Counts per bin of the brick's inside voxels over [lo, hi].
    std::array<uint32_t, kHistogramBins> histogram(const BrickKey& key, const T* brick, T lo, T hi) const {
        std::array<uint32_t, kHistogramBins> hist{};
        if constexpr (std::is_integral_v<T>) {
            const IntegerBins bin{int64_t(lo), int64_t(hi)};
            const uint64_t span = uint64_t(int64_t(hi) - int64_t(lo));
            if (span < brickVoxels() / 4) {
                // Few distinct values: count each value (in four interleaved
                // tables, so that runs of one value do not wait on one
                // counter), then bin each value once.
                std::vector<uint32_t> counts(4 * (span + 1));
                uint32_t* c[4] = {counts.data(), counts.data() + (span + 1), counts.data() + 2 * (span + 1),
                                  counts.data() + 3 * (span + 1)};
                forEachInsideRow(key, brick, [&](const T* row, uint32_t n) {
                    uint32_t i = 0;
                    for (; i + 4 <= n; i += 4)
                        for (int q = 0; q < 4; ++q) c[q][size_t(int64_t(row[i + q]) - int64_t(lo))]++;
                    for (; i < n; ++i) c[0][size_t(int64_t(row[i]) - int64_t(lo))]++;
                });
                for (uint64_t d = 0; d <= span; ++d) {
                    const uint32_t total = c[0][d] + c[1][d] + c[2][d] + c[3][d];
                    if (total) hist[bin(int64_t(lo) + int64_t(d))] += total;
                }
            } else {
                forEachInsideRow(key, brick, [&](const T* row, uint32_t n) {
                    for (uint32_t i = 0; i < n; ++i) hist[bin(int64_t(row[i]))]++;
                });
            }
        } else {
            // bin = (v - min) / span * 32, divided first: a value on a bin's
            // lower edge (min + span * i / 32) lands in bin i exactly, as
            // docs/store-format.md says; multiplying by a rounded 32 / span
            // put some of them in bin i - 1.
            const double mn = double(lo), span = double(hi) - double(lo);
            forEachInsideRow(key, brick, [&](const T* row, uint32_t n) {
                for (uint32_t i = 0; i < n; ++i) {
                    const int b = span > 0 ? int((double(row[i]) - mn) / span * kHistogramBins) : 0;
                    hist[std::min(b, kHistogramBins - 1)]++;
                }
            });
        }
        return hist;
    }

    typename GridT::Ptr newChunkGrid(uint32_t l, uint32_t cx, uint32_t cy, uint32_t cz) const {
        auto grid = GridT::create(GridValue(background_));
        grid->setName(format::chunkGridName(l, cx, cy, cz));
        grid->setTransform(format::gridTransform(info_.spacing, info_.origin, info_.axes, double(1u << l)));
        grid->insertMeta("svi:level", openvdb::Int32Metadata(int32_t(l)));
        if constexpr (std::is_floating_point_v<T>) grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        return grid;
    }

    /// Adds a brick to its chunk grid leaf by leaf (a brick is a whole number
    /// of 8^3 leaves), activating only voxels inside the volume, and encodes
    /// each leaf's values into `leaves` at its slot. The tree's leaves carry
    /// masks only (OpenVDB's PartialCreate): their values never live in the
    /// tree.
    void insertBrick(GridT& grid, const BrickKey& key, const T* brick, format::BloscLeafEncoder& encoder,
                     LeafBytes& leaves, size_t firstSlot) const {
        constexpr uint32_t D = LeafT::DIM;  // leaves store z fastest: offset = x*64 + y*8 + z
        const uint32_t L = B_ / D;
        const auto n = insideExtent(key);
        auto& tree = grid.tree();
        T v[LeafT::SIZE];
        uint8_t planes[LeafT::SIZE * sizeof(GridValue)];
        for (uint32_t lz = 0; lz < n[2]; lz += D)
            for (uint32_t ly = 0; ly < n[1]; ly += D)
                for (uint32_t lx = 0; lx < n[0]; lx += D) {
                    const openvdb::Coord origin(int(key.x * B_ + lx), int(key.y * B_ + ly), int(key.z * B_ + lz));
                    auto* leaf = new LeafT(openvdb::PartialCreate(), origin, GridValue(background_), false);
                    tree.addLeaf(leaf);
                    const uint32_t mx = std::min(D, n[0] - lx), my = std::min(D, n[1] - ly), mz = std::min(D, n[2] - lz);
                    if (mx == D && my == D && mz == D) {
                        leaf->setValuesOn();
                        for (uint32_t k = 0; k < D; ++k)
                            for (uint32_t j = 0; j < D; ++j) {
                                const T* row = brick + (size_t(lz + k) * B_ + (ly + j)) * B_ + lx;
                                for (uint32_t i = 0; i < D; ++i) v[i * D * D + j * D + k] = row[i];
                            }
                    } else {
                        std::fill(v, v + LeafT::SIZE, background_);
                        for (uint32_t i = 0; i < mx; ++i)
                            for (uint32_t j = 0; j < my; ++j)
                                for (uint32_t k = 0; k < mz; ++k) {
                                    const uint32_t offset = i * D * D + j * D + k;
                                    v[offset] = brick[(size_t(lz + k) * B_ + (ly + j)) * B_ + (lx + i)];
                                    leaf->setValueOn(offset);
                                }
                    }
                    shuffle(v, planes);
                    const size_t slot = firstSlot + ((lz / D) * L + ly / D) * L + lx / D;
                    leaves.offset[slot] = leaves.bytes.size();
                    encoder.append(leaves.bytes, planes, sizeof(GridValue), LeafT::SIZE);
                }
    }

    /// A leaf's values at the grid's width, byte-shuffled as Blosc stores
    /// them (byte b of value e at b * SIZE + e, little-endian). A value
    /// narrower than the grid's contributes its own bytes, and the widened
    /// high bytes are its sign: zero for unsigned types, a constant plane the
    /// encoder does not compress again. Bytes are picked out of the values,
    /// not shifted out: GCC 12 at -O3 vectorizes uint8_t(uint32_t(u8) >> 8 * b)
    /// wrongly (it yields the low byte again), which
    /// Store.ChunkGridsHoldTheSourceValuesForOpenVDB catches.
    static void shuffle(const T* v, uint8_t* planes) {
        constexpr size_t n = LeafT::SIZE;
        const auto* bytes = reinterpret_cast<const uint8_t*>(v);
        for (size_t b = 0; b < sizeof(T); ++b)
            for (size_t e = 0; e < n; ++e) planes[b * n + e] = bytes[e * sizeof(T) + b];
        if constexpr (sizeof(T) < sizeof(GridValue)) {
            static_assert(std::is_integral_v<T>);
            uint8_t* high = planes + sizeof(T) * n;
            if constexpr (std::is_signed_v<T>) {
                for (size_t e = 0; e < n; ++e) high[e] = v[e] < 0 ? 0xFF : 0;
                for (size_t b = sizeof(T) + 1; b < sizeof(GridValue); ++b) std::memcpy(planes + b * n, high, n);
            } else {
                std::memset(high, 0, (sizeof(GridValue) - sizeof(T)) * n);
            }
        }
    }

    /// Most bytes a chunk grid of `bricks` stored bricks serializes to: per
    /// 8^3 leaf its value mask, flags, size and a Blosc frame no larger than
    /// the values plus its header; plus the upper nodes.
    size_t serializedBound(size_t bricks) const {
        constexpr size_t leafValues = LeafT::SIZE, leafOverhead = 64 + 1 + 8 + 16;
        return bricks * (brickVoxels() / leafValues) * (leafValues * sizeof(GridValue) + leafOverhead) + kUpperNodeBytes;
    }

    // ---- stage 3: in order to the file ----

    void writeTile(Tile& t) {
        if (!t.grid) return;
        LevelInfo& li = out_.levels[t.level];
        format::ChunkRecord rec = archive_.append(*t.grid);
        rec.level = t.level;
        rec.cx = t.cx;
        rec.cy = t.cy;
        rec.cz = t.bz;
        chunks_.push_back(rec);
        li.storedBricks += t.records.size();
        li.storedBytes += t.records.size() * brickVoxels() * sizeof(T);
        records_.insert(records_.end(), t.records.begin(), t.records.end());
        // The disk starts on the file while tiles are still being built,
        // rather than all of it in commit()'s fsync, after the last tile.
        unsyncedBytes_ += t.grid->body.size();
        if (unsyncedBytes_ >= kWriteBackBytes) {
            file_.writeBack();
            unsyncedBytes_ = 0;
        }
        buffers_.give(std::move(t.grid->body));
        t = Tile{};
    }

    SlabSource& src_;
    const VolumeInfo& info_;
    AtomicFile& file_;
    StoreArchive& archive_;
    const WriteOptions& opt_;
    StoreInfo& out_;
    size_t tilesInFlight_ = 1;
    uint32_t B_ = 32, chunkBricks_ = 16;
    T background_{};
    std::mutex poolMutex_;
    mutable BufferPool<std::string> buffers_;
    mutable BufferPool<std::vector<T>> brickRows_;
    std::vector<Level> levels_;
    std::deque<std::shared_ptr<Tile>> pending_;
    uint64_t nextSlice_ = 0;
    std::vector<format::BrickRecord> records_;
    std::vector<format::ChunkRecord> chunks_;
    bool haveRange_ = false;
    double rangeMin_ = 0, rangeMax_ = 0;
    static constexpr uint64_t kWriteBackBytes = uint64_t(32) << 20;
    uint64_t unsyncedBytes_ = 0;  // appended since the last writeBack()
};

/// Working memory of the writer. Each level fills one layer while the
/// tiles in flight hold earlier ones: a level's buffers (its pool included)
/// never outnumber 1 + the tiles in flight. Per tile in flight, on top: its
/// encoded leaves with their mask-only tree nodes, and its serialized grid,
/// each within `tree` (the values at the grid's width plus 10%: a Blosc
/// frame adds 25 bytes to a 2 KiB leaf, a mask-only node ~110), and the row
/// of bricks being gathered.
struct WorkingSet {
    uint64_t layers = 0, perTile = 0;
    size_t tiles = 1;
    uint64_t bytes() const { return layers * (1 + tiles) + tiles * perTile; }
};

WorkingSet workingSet(const VolumeInfo& info, uint32_t B, uint64_t budget) {
    WorkingSet w;
    const uint32_t L = format::levelCount(info.dims, B);
    for (uint32_t l = 0; l < L; ++l) {
        Dims d = format::levelDims(info.dims, l);
        w.layers += d[0] * d[1] * B * bytesOf(info.type);
    }
    const uint64_t gridValueBytes = std::max<uint64_t>(4, bytesOf(info.type));
    const uint64_t chunk = std::max<uint64_t>(B, kChunkVoxels / B * B);
    auto roundUp = [&](uint64_t n) { return (n + B - 1) / B * B; };
    const uint64_t tileVoxels = std::min(chunk, roundUp(info.dims[0])) * std::min(chunk, roundUp(info.dims[1])) * B;
    const uint64_t tree = tileVoxels * gridValueBytes * 11 / 10;
    const uint64_t brickRow = std::min(chunk, roundUp(info.dims[0])) * B * B * bytesOf(info.type);
    w.perTile = 2 * tree + kUpperNodeBytes + brickRow;
    // Enough tiles for every core plus one being cut and one being written;
    // fewer when the budget is tight (one still converts, on one core).
    const size_t most = size_t(std::max(1, tbb::this_task_arena::max_concurrency())) + 2;
    const uint64_t one = w.layers + w.perTile;  // bytes of each tile in flight
    w.tiles = budget > w.layers ? size_t(std::clamp<uint64_t>((budget - w.layers) / one, 1, most)) : 1;
    return w;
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
void writeAll(SlabSource& src, AtomicFile& file, StoreArchive& archive, const WriteOptions& opt, StoreInfo& out,
              size_t tiles) {
    Writer<T> w(src, file, archive, opt, out, tiles);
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
    archive.add(index, size_t(table.size()) + (size_t(1) << 20));  // the table, plus the grid's own bytes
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
    const WorkingSet working = workingSet(info, B, opt.memoryBytes);
    const uint64_t need = working.bytes();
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
        StoreArchive archive(file.stream());
        withValueType(info.type, [&](auto tag) {
            writeAll<decltype(tag)>(source, file, archive, opt, out, working.tiles);
        });
        file.commit();
    } catch (const std::ios_base::failure& e) {
        throw IoError("writing " + path + " failed: " + std::strerror(errno));
    }
    out.fileBytes = fs::file_size(target);
    return summary;
}

}  // namespace svi::sparse
