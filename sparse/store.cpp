// Store reader: validates a store in steps (OpenVDB file, svi format tag and
// version, geometry fields, brick table) and decodes bricks on demand straight
// from the chunk grids' leaf buffers in the file.
//
// Why not OpenVDB's delayed loading: it loads a leaf through a fresh stream
// over a mapping of the whole file (a stat and several allocations per 8^3
// leaf), keeps every loaded leaf resident in its chunk's tree (int32 leaves:
// four times a u8 brick) until the grid is dropped, and serialises readers
// on one tree. Here a chunk grid's topology is parsed once into a leaf index
// (where each leaf's buffer lies), and a brick read decodes its leaves with
// OpenVDB's own value reader from bytes read with pread, into the brick
// directly, holding no lock while it decodes.
#include "sparse/store.h"

#include <openvdb/io/Archive.h>
#include <openvdb/io/Compression.h>
#include <openvdb/io/File.h>
#include <openvdb/io/io.h>
#include <openvdb/openvdb.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <istream>
#include <list>
#include <mutex>
#include <stdexcept>
#include <streambuf>
#include <type_traits>
#include <unordered_map>
#include <unordered_set>

#include "sparse/affine.h"
#include "sparse/errors.h"
#include "sparse/store_format.h"

namespace svi::sparse {

namespace {

uint64_t packKey(const BrickKey& k) {
    return (uint64_t(k.level) << 57) | (uint64_t(k.z) << 38) | (uint64_t(k.y) << 19) | uint64_t(k.x);
}

template <class M, class V>
V requireMeta(const openvdb::MetaMap& meta, const std::string& file, const char* key) {
    auto m = meta[key];
    if (!m) throw InputError(file, key, "missing from the store's metadata");
    auto typed = openvdb::DynamicPtrCast<const M>(m);
    if (!typed) throw InputError(file, key, "has type " + m->typeName() + ", expected " + M::staticTypeName());
    return typed->value();
}

/// Calls f with std::type_identity of the chunk grids' OpenVDB grid type
/// (docs/store-format.md, "How each voxel type is kept").
template <class F>
decltype(auto) withGridType(ValueType type, F&& f) {
    switch (type) {
    case ValueType::U32: return f(std::type_identity<openvdb::Int64Grid>{});
    case ValueType::F32: return f(std::type_identity<openvdb::FloatGrid>{});
    case ValueType::F64: return f(std::type_identity<openvdb::DoubleGrid>{});
    default: return f(std::type_identity<openvdb::Int32Grid>{});
    }
}

/// A seekable, read-only stream buffer over the bytes [begin, begin + size)
/// of a file, filled with pread a window at a time; positions are relative to
/// begin. pread rather than a mapping: the file's pages stay in the page cache
/// and out of this process's resident set, and threads read concurrently.
class FileRangeBuf final : public std::streambuf {
public:
    FileRangeBuf(int fd, std::vector<char>& window) : fd_(fd), window_(window) {}

    void reset(uint64_t begin, uint64_t size) {
        begin_ = begin;
        size_ = size;
        windowPos_ = 0;
        setg(window_.data(), window_.data(), window_.data());
    }

protected:
    int_type underflow() override {
        if (gptr() < egptr()) return traits_type::to_int_type(*gptr());
        return fill(position()) ? traits_type::to_int_type(*gptr()) : traits_type::eof();
    }

    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override {
        if (!(which & std::ios_base::in)) return pos_type(off_type(-1));
        const int64_t base = dir == std::ios_base::beg ? 0 : dir == std::ios_base::cur ? int64_t(position()) : int64_t(size_);
        const int64_t target = base + int64_t(off);
        if (target < 0 || uint64_t(target) > size_) return pos_type(off_type(-1));
        const uint64_t t = uint64_t(target);
        if (t >= windowPos_ && t <= windowPos_ + uint64_t(egptr() - eback())) {
            setg(eback(), eback() + (t - windowPos_), egptr());
        } else {
            windowPos_ = t;  // read on demand from there
            setg(window_.data(), window_.data(), window_.data());
        }
        return pos_type(off_type(t));
    }

    pos_type seekpos(pos_type p, std::ios_base::openmode which) override {
        return seekoff(off_type(p), std::ios_base::beg, which);
    }

private:
    uint64_t position() const { return windowPos_ + uint64_t(gptr() - eback()); }

    bool fill(uint64_t at) {
        if (at >= size_) return false;
        const size_t want = size_t(std::min<uint64_t>(window_.size(), size_ - at));
        size_t got = 0;
        while (got < want) {
            const ssize_t n = ::pread(fd_, window_.data() + got, want - got, off_t(begin_ + at + got));
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) break;
            got += size_t(n);
        }
        if (got == 0) return false;
        windowPos_ = at;
        setg(window_.data(), window_.data(), window_.data() + got);
        return true;
    }

    int fd_;
    std::vector<char>& window_;
    uint64_t begin_ = 0, size_ = 0, windowPos_ = 0;
};

/// io::Archive reads a grid's compression flags with a protected helper.
struct ArchiveReader : openvdb::io::Archive {
    using openvdb::io::Archive::readGridCompression;
};

/// The OpenVDB file's versions, which tag every stream its readers parse.
struct FileVersion {
    openvdb::VersionId library;
    uint32_t file = 0;
};

/// Where each leaf buffer of one chunk grid lies: what the reader cache holds
/// per open chunk. Per brick of the chunk, (B/8)^3 entries, x fastest in leaf
/// units, each a byte range relative to the chunk body (size 0: no leaf).
struct ChunkIndex {
    struct Leaf {
        uint32_t offset = 0, size = 0;
    };
    static constexpr uint32_t kNone = UINT32_MAX;

    uint64_t bodyOffset = 0;           // the chunk body in the file
    uint32_t compression = 0;          // the grid's data compression flags
    bool halfFloat = false;
    alignas(8) std::array<char, 8> background{};  // the tree's background, in the grid's value type (read through a ValueT*)
    std::vector<uint32_t> firstLeaf;   // per brick of the chunk (x + C * y): its first entry, or kNone
    std::vector<Leaf> leaves;

    uint64_t bytes() const {
        return sizeof(ChunkIndex) + firstLeaf.capacity() * sizeof(uint32_t) + leaves.capacity() * sizeof(Leaf);
    }
};

/// Tags a stream as OpenVDB's archive reader does before a grid's buffers.
void tagStream(std::istream& is, const FileVersion& version, const ChunkIndex& index) {
    openvdb::io::setVersion(is, version.library, version.file);
    openvdb::io::setDataCompression(is, index.compression);
    openvdb::io::setGridBackgroundValuePtr(is, index.background.data());
}

/// Parses a chunk grid's body (its bytes already checked against the chunk
/// table) as io::Archive::readGrid does up to the leaf buffers, then walks
/// the buffers without decompressing them to note where each leaf lies.
template <class GridT>
std::shared_ptr<ChunkIndex> indexChunk(int fd, const format::ChunkRecord& c, const StoreInfo& info,
                                       uint32_t chunkBricks, const FileVersion& version, const std::string& where) {
    using LeafT = typename GridT::TreeType::LeafNodeType;
    using ValueT = typename GridT::ValueType;
    using MaskT = typename LeafT::NodeMaskType;
    static_assert(sizeof(ValueT) <= sizeof(ChunkIndex::background));
    constexpr uint32_t D = LeafT::DIM;
    const uint32_t B = info.brickSize, L = B / D, C = chunkBricks;
    auto bad = [&](const std::string& what) { return CorruptBrick(where + " " + what); };
    if (c.bytes >= (uint64_t(1) << 32)) throw bad("is larger than 4 GiB");

    std::vector<char> window(size_t(256) << 10);
    FileRangeBuf buf(fd, window);
    buf.reset(c.offset, c.bytes);
    std::istream is(&buf);
    openvdb::io::setVersion(is, version.library, version.file);
    ArchiveReader::readGridCompression(is);
    auto grid = GridT::create();
    grid->readMeta(is);
    openvdb::io::setGridClass(is, grid->getGridClass());
    grid->readTransform(is);
    grid->readTopology(is);
    if (!is) throw bad("ends inside its topology");

    auto index = std::make_shared<ChunkIndex>();
    index->bodyOffset = c.offset;
    index->compression = openvdb::io::getDataCompression(is);
    index->halfFloat = grid->saveFloatAsHalf();
    const ValueT background = grid->background();
    std::memcpy(index->background.data(), &background, sizeof background);
    index->firstLeaf.assign(size_t(C) * C, ChunkIndex::kNone);
    // The leaf buffers follow the topology in the order Tree::readBuffers
    // reads them: the root's children in key order, then every internal
    // node's children by offset.
    for (auto n1 = grid->tree().root().cbeginChildOn(); n1; ++n1)
        for (auto n2 = n1->cbeginChildOn(); n2; ++n2)
            for (auto leaf = n2->cbeginChildOn(); leaf; ++leaf) {
                const openvdb::Coord o = leaf->origin();
                const uint64_t at = uint64_t(is.tellg());
                MaskT mask;
                mask.load(is);
                openvdb::io::readCompressedValues<ValueT, MaskT>(is, nullptr, LeafT::SIZE, mask, index->halfFloat);
                if (!is) throw bad("ends inside its leaf buffers");
                const uint64_t end = uint64_t(is.tellg());
                if (o.x() < 0 || o.y() < 0 || o.z() < 0) throw bad("has a leaf at negative coordinates");
                const uint32_t bx = uint32_t(o.x()) / B, by = uint32_t(o.y()) / B, bz = uint32_t(o.z()) / B;
                if (bx / C != c.cx || by / C != c.cy || bz != c.cz) throw bad("has a leaf outside its chunk");
                uint32_t& first = index->firstLeaf[(bx % C) + size_t(C) * (by % C)];
                if (first == ChunkIndex::kNone) {
                    first = uint32_t(index->leaves.size());
                    index->leaves.resize(index->leaves.size() + size_t(L) * L * L);
                }
                const uint32_t i = (uint32_t(o.x()) % B) / D + L * ((uint32_t(o.y()) % B) / D + L * ((uint32_t(o.z()) % B) / D));
                index->leaves[first + i] = {uint32_t(at), uint32_t(end - at)};
            }
    if (uint64_t(is.tellg()) != c.bytes) throw bad("does not end where the chunk table says");
    index->leaves.shrink_to_fit();
    return index;
}

/// Transposes an 8x8 matrix of bytes held as eight little-endian words (row
/// i = word i, column k = byte k): afterwards word k holds column k.
inline void transpose8x8(std::array<uint64_t, 8>& r) {
    for (int i = 0; i < 8; i += 2) {  // 2x2 blocks of bytes
        const uint64_t t = ((r[i] >> 8) ^ r[i + 1]) & 0x00FF00FF00FF00FFull;
        r[i + 1] ^= t;
        r[i] ^= t << 8;
    }
    for (int i : {0, 1, 4, 5}) {  // 2x2 blocks of byte pairs
        const uint64_t t = ((r[i] >> 16) ^ r[i + 2]) & 0x0000FFFF0000FFFFull;
        r[i + 2] ^= t;
        r[i] ^= t << 16;
    }
    for (int i = 0; i < 4; ++i) {  // 2x2 blocks of four bytes
        const uint64_t t = ((r[i] >> 32) ^ r[i + 4]) & 0x00000000FFFFFFFFull;
        r[i + 4] ^= t;
        r[i] ^= t << 32;
    }
}

/// Copies a decoded leaf (z fastest: offset x*64 + y*8 + z) into a brick of
/// side B (x fastest) at (lx, ly, lz), its first n[0] x n[1] x n[2] voxels
/// (fewer than 8 at the volume's far border), converting to the native type.
template <class T, class ValueT>
void copyLeaf(const ValueT* values, T* out, uint32_t B, uint32_t lx, uint32_t ly, uint32_t lz,
              const std::array<uint32_t, 3>& n) {
    constexpr uint32_t D = 8;
    if constexpr (sizeof(T) == 1) {
        if (n[0] == D && n[1] == D && n[2] == D) {
            // Whole 1-byte leaves: convert in order, then turn each y-slice
            // (rows x, columns z) into z rows of 8 x-voxels with one transpose.
            std::array<T, D * D * D> bytes;
            for (uint32_t i = 0; i < D * D * D; ++i) bytes[i] = T(values[i]);
            std::array<uint64_t, 8> r;
            for (uint32_t j = 0; j < D; ++j) {
                for (uint32_t i = 0; i < D; ++i) std::memcpy(&r[i], &bytes[i * D * D + j * D], 8);
                transpose8x8(r);
                for (uint32_t k = 0; k < D; ++k) std::memcpy(out + (size_t(lz + k) * B + (ly + j)) * B + lx, &r[k], 8);
            }
            return;
        }
    }
    for (uint32_t k = 0; k < n[2]; ++k)
        for (uint32_t j = 0; j < n[1]; ++j) {
            T* row = out + (size_t(lz + k) * B + (ly + j)) * B + lx;
            const ValueT* v = values + j * D + k;
            for (uint32_t i = 0; i < n[0]; ++i) row[i] = T(v[i * D * D]);
        }
}

/// Leaves whose buffers lie at most this far apart are read with one pread:
/// a brick's leaves lie in runs of B/8 (a z-row of leaves), the runs of one
/// x-slice of leaves a few KiB apart, and a system call costs about what
/// copying 8 KiB from the page cache does. A read is at most kMaxRunBytes
/// unless one leaf is larger.
constexpr uint64_t kRunGapBytes = 8192;
constexpr uint64_t kMaxRunBytes = 256 << 10;

/// Decodes one brick from its chunk's leaves into `out` (x fastest);
/// voxels outside the volume and where no leaf is stored read as background.
template <class GridT, class T>
void decodeBrick(int fd, const ChunkIndex& index, const StoreInfo& info, uint32_t chunkBricks,
                 const FileVersion& version, const BrickKey& key, T* out) {
    using LeafT = typename GridT::TreeType::LeafNodeType;
    using ValueT = typename GridT::ValueType;
    using MaskT = typename LeafT::NodeMaskType;
    constexpr uint32_t D = LeafT::DIM;
    static_assert(D == 8, "copyLeaf expects 8^3 leaves");
    const uint32_t B = info.brickSize, L = B / D, C = chunkBricks;
    const Dims& dims = info.levels[key.level].dims;
    const uint32_t first = index.firstLeaf[(key.x % C) + size_t(C) * (key.y % C)];
    std::array<uint16_t, 512> order;  // the brick's leaves in file order (at most (64/8)^3)
    uint32_t count = 0;
    const ChunkIndex::Leaf* leaves = first == ChunkIndex::kNone ? nullptr : index.leaves.data() + first;
    if (leaves)
        for (uint32_t i = 0; i < L * L * L; ++i)
            if (leaves[i].size) order[count++] = uint16_t(i);
    // Background where no leaf covers the brick (absent leaves, voxels outside the volume).
    const bool inside = (uint64_t(key.x) + 1) * B <= dims[0] && (uint64_t(key.y) + 1) * B <= dims[1] &&
                        (uint64_t(key.z) + 1) * B <= dims[2];
    if (count < L * L * L || !inside) std::fill(out, out + size_t(B) * B * B, T(info.background));
    std::sort(order.begin(), order.begin() + count,
              [&](uint16_t a, uint16_t b) { return leaves[a].offset < leaves[b].offset; });

    thread_local std::vector<char> window;
    FileRangeBuf buf(fd, window);
    std::istream is(&buf);
    tagStream(is, version, index);
    std::array<ValueT, LeafT::SIZE> values;
    for (uint32_t r = 0; r < count;) {
        const uint64_t runStart = leaves[order[r]].offset;
        uint64_t runEnd = runStart + leaves[order[r]].size;
        uint32_t s = r + 1;
        for (; s < count; ++s) {
            const auto& e = leaves[order[s]];
            if (e.offset > runEnd + kRunGapBytes || e.offset + e.size - runStart > kMaxRunBytes) break;
            runEnd = std::max<uint64_t>(runEnd, e.offset + e.size);
        }
        if (window.size() < runEnd - runStart) window.resize(size_t(runEnd - runStart));
        buf.reset(index.bodyOffset + runStart, runEnd - runStart);
        is.clear();
        for (; r < s; ++r) {
            const uint32_t li = order[r];
            const auto& e = leaves[li];
            is.seekg(std::streamoff(e.offset - runStart));
            MaskT mask;
            mask.load(is);
            openvdb::io::readCompressedValues<ValueT, MaskT>(is, values.data(), LeafT::SIZE, mask, index.halfFloat);
            if (!is || uint64_t(is.tellg()) != e.offset - runStart + e.size)
                throw std::runtime_error("a leaf buffer does not decode to its recorded size");
            const uint32_t lx = (li % L) * D, ly = (li / L % L) * D, lz = (li / (L * L)) * D;
            const uint64_t ox = uint64_t(key.x) * B + lx, oy = uint64_t(key.y) * B + ly, oz = uint64_t(key.z) * B + lz;
            if (ox >= dims[0] || oy >= dims[1] || oz >= dims[2]) continue;
            const std::array<uint32_t, 3> n{uint32_t(std::min<uint64_t>(D, dims[0] - ox)),
                                            uint32_t(std::min<uint64_t>(D, dims[1] - oy)),
                                            uint32_t(std::min<uint64_t>(D, dims[2] - oz))};
            copyLeaf(values.data(), out, B, lx, ly, lz, n);
        }
    }
}

}  // namespace

int StoreInfo::histogramBin(double v) const {
    const double span = valueRange[1] - valueRange[0];
    if (!(span > 0)) return 0;
    return std::clamp(int((v - valueRange[0]) / span * kHistogramBins), 0, kHistogramBins - 1);
}

struct Store::Impl {
    ~Impl() {
        if (fd >= 0) ::close(fd);
    }

    /// Checks a chunk grid's bytes against the chunk table before OpenVDB
    /// parses them (it may crash on corrupt leaf data instead of throwing).
    void verify(const std::string& name) const {
        auto it = chunks.find(name);
        if (it == chunks.end()) throw CorruptBrick(path + ": chunk grid " + name + " is missing from the chunk table");
        const format::ChunkRecord& c = it->second;
        std::ifstream in(path, std::ios::binary);
        in.seekg(std::streamoff(c.offset));
        std::vector<char> buf(1 << 20);
        uint32_t crc = format::checksum(nullptr, 0);
        uint64_t left = c.bytes;
        while (left > 0 && in) {
            in.read(buf.data(), std::streamsize(std::min<uint64_t>(left, buf.size())));
            crc = format::checksumAppend(crc, buf.data(), size_t(in.gcount()));
            left -= uint64_t(in.gcount());
        }
        if (left != 0 || crc != c.crc)
            throw CorruptBrick(path + ": chunk grid " + name + " fails its checksum (the file is damaged)");
        // The body does not name its grid type; the grid descriptor does.
        std::string type;
        try {
            type = file->readGridMetadata(name)->type();
        } catch (const std::exception& e) {  // openvdb::Exception, or a failure of the standard library
            throw CorruptBrick(path + ": chunk grid " + name + " cannot be read: " + e.what());
        }
        const std::string expected = withGridType(info.type, [](auto g) { return decltype(g)::type::gridType(); });
        if (type != expected) throw CorruptBrick(path + ": chunk grid " + name + " has unexpected type " + type);
    }

    std::string path;
    StoreInfo info;
    uint32_t chunkBricks = 16;
    std::vector<format::BrickRecord> records;
    std::unordered_map<uint64_t, size_t> byKey;
    std::unordered_map<std::string, format::ChunkRecord> chunks;
    int fd = -1;  // the store file, read with pread (thread-safe)
    FileVersion version;

    mutable std::mutex mutex;  // io::File and the chunk cache are not thread-safe
    std::unique_ptr<openvdb::io::File> file;
    struct OpenChunk {
        std::string name;
        std::shared_ptr<const ChunkIndex> index;  // shared with reads decoding from it
        uint64_t bytes = 0;
    };
    mutable std::list<OpenChunk> open;  // most recent first
    mutable ReaderCacheStats cache{kDefaultReaderCacheBytes};
    mutable std::unordered_set<std::string> verified;  // chunk grids whose checksum passed

    /// The leaf index of a chunk grid, parsed when the chunk is not open.
    std::shared_ptr<const ChunkIndex> chunk(const std::string& name) const {
        for (auto it = open.begin(); it != open.end(); ++it)
            if (it->name == name) {
                open.splice(open.begin(), open, it);
                return open.front().index;
            }
        // The whole chunk body is checked once per process: re-opening a
        // dropped chunk then parses only its topology and leaf headers,
        // instead of checking every byte again. The store is read-only while open.
        const bool first = verified.insert(name).second;
        if (first) {
            try {
                verify(name);
            } catch (...) {
                verified.erase(name);
                throw;
            }
        }
        const format::ChunkRecord& rec = chunks.at(name);
        const std::string where = path + ": chunk grid " + name;
        std::shared_ptr<const ChunkIndex> index;
        try {
            index = withGridType(info.type, [&](auto g) -> std::shared_ptr<const ChunkIndex> {
                return indexChunk<typename decltype(g)::type>(fd, rec, info, chunkBricks, version, where);
            });
        } catch (const CorruptBrick&) {
            throw;
        } catch (const std::exception& e) {  // openvdb::Exception, or a stream or allocation failure
            throw CorruptBrick(where + " cannot be read: " + e.what());
        }
        cache.chunksOpened++;
        if (first) cache.bytesRead += rec.bytes;
        const uint64_t bytes = index->bytes();
        cache.bytes += bytes;
        open.push_front({name, index, bytes});
        return index;
    }

    /// Drops least recently used chunks until the cache holds at most its
    /// limit. A read still decoding from a dropped chunk keeps its index alive.
    void trim() const {
        while (!open.empty() && cache.bytes > cache.limitBytes) {
            cache.bytes -= open.back().bytes;
            open.pop_back();
            cache.chunksDropped++;
        }
    }
};

Store::Store(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Store::~Store() = default;

std::unique_ptr<Store> Store::open(const std::string& path) {
    format::initialize();
    namespace fs = std::filesystem;
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) throw InputError(path, "", "no such store file");

    auto impl = std::make_unique<Impl>();
    impl->path = path;
    impl->file = std::make_unique<openvdb::io::File>(path);
    // Step 1: an OpenVDB file at all. Without delayed loading OpenVDB neither
    // maps nor copies the file: the reader reads leaf buffers itself. Its
    // header's lengths are checked first: OpenVDB allocates them unchecked.
    format::checkVdbHeader(path, /*stream=*/false);
    try {
        impl->file->open(/*delayLoad=*/false);
    } catch (const std::exception& e) {  // openvdb::Exception, or a stream failure of the standard library
        throw InputError(path, "", std::string("not a readable OpenVDB file: ") + e.what());
    }
    impl->version = {impl->file->libraryVersion(), impl->file->fileVersion()};
    // The reader parses chunk grids as OpenVDB reads this file format and
    // later ones (a store is written by OpenVDB 10 or newer: version 224).
    if (impl->version.file < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION)
        throw InputError(path, "", "OpenVDB file format " + std::to_string(impl->version.file) +
                                       " is older than any svi store");
    impl->fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (impl->fd < 0) throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
    // Step 2: an svi store of a version we read.
    auto meta = impl->file->getMetadata();
    auto tag = (*meta)[format::kFormat];
    if (!tag || tag->str() != format::kFormatName)
        throw InputError(path, format::kFormat, "not an svi store (an OpenVDB file without svi metadata; convert it with 'svi convert')");
    const int version = requireMeta<openvdb::Int32Metadata, int32_t>(*meta, path, format::kVersion);
    // Version 1 predates the axes: its volumes are axis-aligned (identity axes).
    if (version != 1 && version != int(kStoreFormatVersion))
        throw InputError(path, format::kVersion, "store format version " + std::to_string(version) +
                                                      " is not supported (this svi reads versions 1 to " +
                                                      std::to_string(kStoreFormatVersion) + ")");
    // Step 3: geometry.
    StoreInfo& info = impl->info;
    auto dims = requireMeta<openvdb::Vec3IMetadata, openvdb::Vec3i>(*meta, path, format::kDims);
    for (int a = 0; a < 3; ++a) {
        if (dims[a] <= 0) throw InputError(path, format::kDims, "dimensions must be positive");
        info.dims[a] = uint64_t(dims[a]);
    }
    auto sp = requireMeta<openvdb::Vec3DMetadata, openvdb::Vec3d>(*meta, path, format::kSpacing);
    auto org = requireMeta<openvdb::Vec3DMetadata, openvdb::Vec3d>(*meta, path, format::kOrigin);
    for (int a = 0; a < 3; ++a) { info.spacing[a] = sp[a]; info.origin[a] = org[a]; }
    if (version >= 2) {
        for (int a = 0; a < 3; ++a) {
            auto ax = requireMeta<openvdb::Vec3DMetadata, openvdb::Vec3d>(*meta, path, format::kAxis[a]);
            for (int r = 0; r < 3; ++r) info.axes[a][r] = ax[r];
        }
        checkAxes(info.axes, path, "svi:axis_i/svi:axis_j/svi:axis_k");
        info.worldFrame = requireMeta<openvdb::StringMetadata, std::string>(*meta, path, format::kWorldFrame);
    }
    auto typeName = requireMeta<openvdb::StringMetadata, std::string>(*meta, path, format::kValueType);
    auto type = parseValueType(typeName);
    if (!type) throw InputError(path, format::kValueType, "unknown value type '" + typeName + "'");
    info.type = *type;
    const int brick = requireMeta<openvdb::Int32Metadata, int32_t>(*meta, path, format::kBrickSize);
    if (brick != 8 && brick != 16 && brick != 32 && brick != 64)
        throw InputError(path, format::kBrickSize, "brick size " + std::to_string(brick) + " is not 8, 16, 32 or 64");
    info.brickSize = uint32_t(brick);
    const int chunkBricks = requireMeta<openvdb::Int32Metadata, int32_t>(*meta, path, format::kChunkBricks);
    if (chunkBricks <= 0) throw InputError(path, format::kChunkBricks, "must be positive");
    impl->chunkBricks = uint32_t(chunkBricks);
    info.background = requireMeta<openvdb::DoubleMetadata, double>(*meta, path, format::kBackground);
    info.sourcePath = (*meta)[format::kSourceFile] ? (*meta)[format::kSourceFile]->str() : "";
    info.sourceFormat = (*meta)[format::kSourceFormat] ? (*meta)[format::kSourceFormat]->str() : "";
    VolumeInfo check;
    check.dims = info.dims;
    check.type = info.type;
    check.spacing = info.spacing;
    check.origin = info.origin;
    check.axes = info.axes;
    validate(check, path);
    const int levels = requireMeta<openvdb::Int32Metadata, int32_t>(*meta, path, format::kLevels);
    if (levels != int(format::levelCount(info.dims, info.brickSize)))
        throw InputError(path, format::kLevels, "level count " + std::to_string(levels) + " does not match dims and brick size");
    for (int l = 0; l < levels; ++l) {
        LevelInfo li;
        li.dims = format::levelDims(info.dims, uint32_t(l));
        for (int a = 0; a < 3; ++a) li.bricks[a] = uint32_t((li.dims[a] + info.brickSize - 1) / info.brickSize);
        li.totalBricks = uint64_t(li.bricks[0]) * li.bricks[1] * li.bricks[2];
        info.levels.push_back(li);
    }
    // Step 4: the index grid and its brick table.
    openvdb::GridBase::Ptr index;
    try {
        index = impl->file->readGridMetadata(format::kIndexGrid);
    } catch (const std::exception& e) {  // openvdb::Exception, or a failure of the standard library
        throw InputError(path, format::kIndexGrid, std::string("index grid missing or unreadable (incomplete store?): ") + e.what());
    }
    auto table = openvdb::DynamicPtrCast<format::IndexTableMetadata>((*index)[format::kIndexTable]);
    if (!table) throw InputError(path, format::kIndexTable, "index table missing or of the wrong type");
    auto range = requireMeta<openvdb::Vec2DMetadata, openvdb::Vec2d>(*index, path, format::kValueRange);
    info.valueRange = {range[0], range[1]};
    if (auto nf = openvdb::DynamicPtrCast<openvdb::Int64Metadata>((*index)[format::kNonFinite]))
        info.nonFiniteVoxels = uint64_t(nf->value());
    impl->records = std::move(table->bricks);
    info.fileBytes = fs::file_size(path, ec);
    for (const auto& c : table->chunks) {
        if (c.offset > info.fileBytes || c.bytes > info.fileBytes - c.offset)
            throw InputError(path, format::kIndexTable, "chunk record lies outside the file (truncated store?)");
        impl->chunks[format::chunkGridName(c.level, c.cx, c.cy, c.cz)] = c;
    }
    const uint64_t brickBytes = info.brickBytes();
    for (size_t i = 0; i < impl->records.size(); ++i) {
        const BrickKey& k = impl->records[i].key;
        if (k.level >= info.levels.size() || k.x >= info.levels[k.level].bricks[0] ||
            k.y >= info.levels[k.level].bricks[1] || k.z >= info.levels[k.level].bricks[2])
            throw InputError(path, format::kIndexTable, "brick record " + std::to_string(i) + " lies outside the volume");
        if (!impl->byKey.emplace(packKey(k), i).second)
            throw InputError(path, format::kIndexTable, "brick record " + std::to_string(i) + " is a duplicate");
        info.levels[k.level].storedBricks++;
        info.levels[k.level].storedBytes += brickBytes;
    }
    return std::unique_ptr<Store>(new Store(std::move(impl)));
}

const StoreInfo& Store::info() const { return impl_->info; }
const std::string& Store::path() const { return impl_->path; }

std::optional<BrickStats> Store::stats(const BrickKey& key) const {
    auto it = impl_->byKey.find(packKey(key));
    if (it == impl_->byKey.end()) return std::nullopt;
    return impl_->records[it->second].stats;
}

std::vector<BrickKey> Store::storedBricks(uint32_t level) const {
    std::vector<BrickKey> keys;
    for (const auto& r : impl_->records)
        if (r.key.level == level) keys.push_back(r.key);
    std::sort(keys.begin(), keys.end(), [](const BrickKey& a, const BrickKey& b) {
        return std::tie(a.z, a.y, a.x) < std::tie(b.z, b.y, b.x);
    });
    return keys;
}

void Store::read(const BrickKey& key, std::span<std::byte> out) const {
    const StoreInfo& info = impl_->info;
    if (out.size() != info.brickBytes())
        throw std::invalid_argument("Store::read: buffer of " + std::to_string(out.size()) + " bytes, brick needs " +
                                    std::to_string(info.brickBytes()));
    auto it = impl_->byKey.find(packKey(key));
    if (it == impl_->byKey.end()) {
        withValueType(info.type, [&](auto tag) {
            using T = decltype(tag);
            T* p = reinterpret_cast<T*>(out.data());
            std::fill(p, p + out.size() / sizeof(T), T(info.background));
        });
        return;
    }

    const auto& rec = impl_->records[it->second];
    const std::string name =
        format::chunkGridName(key.level, key.x / impl_->chunkBricks, key.y / impl_->chunkBricks, key.z);
    std::shared_ptr<const ChunkIndex> index;
    {
        std::lock_guard lock(impl_->mutex);
        index = impl_->chunk(name);
        impl_->trim();
        impl_->cache.peakBytes = std::max(impl_->cache.peakBytes, impl_->cache.bytes);
    }
    auto brick = [&] {
        return impl_->path + ": brick " + std::to_string(key.level) + "/" + std::to_string(key.x) + "," +
               std::to_string(key.y) + "," + std::to_string(key.z);
    };
    try {
        withValueType(info.type, [&](auto tag) {
            using T = decltype(tag);
            withGridType(info.type, [&](auto g) {
                decodeBrick<typename decltype(g)::type, T>(impl_->fd, *index, info, impl_->chunkBricks,
                                                           impl_->version, key, reinterpret_cast<T*>(out.data()));
            });
        });
    } catch (const std::exception& e) {  // openvdb::Exception, a stream failure, a leaf of the wrong size
        throw CorruptBrick(brick() + " cannot be decoded: " + e.what());
    }
    if (format::checksum(out.data(), out.size()) != rec.stats.checksum) throw CorruptBrick(brick() + " fails its checksum");
}

void Store::setCacheLimit(uint64_t bytes) const {
    std::lock_guard lock(impl_->mutex);
    impl_->cache.limitBytes = bytes;
    impl_->trim();
}

ReaderCacheStats Store::cacheStats() const {
    std::lock_guard lock(impl_->mutex);
    return impl_->cache;
}

std::vector<uint64_t> Store::histogram(uint32_t level, int bins) const {
    const StoreInfo& info = impl_->info;
    std::vector<uint64_t> h(size_t(std::max(bins, 1)), 0);
    if (level >= info.levels.size()) return h;
    const double lo = info.valueRange[0], span = info.valueRange[1] - info.valueRange[0];
    auto bin = [&](double v) {
        return span > 0 ? size_t(std::clamp(int((v - lo) / span * bins), 0, bins - 1)) : size_t(0);
    };
    uint64_t counted = 0;
    for (const auto& r : impl_->records) {
        if (r.key.level != level) continue;
        const double w = (r.stats.max - r.stats.min) / kHistogramBins;
        for (int b = 0; b < kHistogramBins; ++b) {
            h[bin(r.stats.min + (b + 0.5) * w)] += r.stats.histogram[b];
            counted += r.stats.histogram[b];
        }
    }
    h[bin(info.background)] += voxelCount(info.levels[level].dims) - counted;
    return h;
}

namespace {
std::string formatVec(const Vec3d& v) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%.9g,%.9g,%.9g", v[0], v[1], v[2]);
    return buf;
}
}  // namespace

std::optional<std::string> firstDifference(const Store& a, const Store& b) {
    const StoreInfo &x = a.info(), &y = b.info();
    auto dimsText = [](const Dims& d) { return std::to_string(d[0]) + "x" + std::to_string(d[1]) + "x" + std::to_string(d[2]); };
    auto num = [](double v) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.9g", v);
        return std::string(buf);
    };
    if (x.dims != y.dims) return "dims differ (" + dimsText(x.dims) + " against " + dimsText(y.dims) + ")";
    if (x.type != y.type) return "value types differ";
    if (x.spacing != y.spacing) return "spacings differ (" + formatVec(x.spacing) + " against " + formatVec(y.spacing) + ")";
    if (x.origin != y.origin) return "origins differ (" + formatVec(x.origin) + " against " + formatVec(y.origin) + ")";
    if (x.axes != y.axes) return "axes differ (" + describeAxes(x.axes) + " against " + describeAxes(y.axes) + ")";
    if (x.worldFrame != y.worldFrame) return "world frames differ (" + x.worldFrame + " against " + y.worldFrame + ")";
    if (x.brickSize != y.brickSize)
        return "brick sizes differ (" + std::to_string(x.brickSize) + " against " + std::to_string(y.brickSize) + ")";
    if (x.background != y.background) return "backgrounds differ (" + num(x.background) + " against " + num(y.background) + ")";
    if (x.valueRange != y.valueRange)
        return "value ranges differ (" + num(x.valueRange[0]) + ".." + num(x.valueRange[1]) + " against " +
               num(y.valueRange[0]) + ".." + num(y.valueRange[1]) + ")";
    std::vector<std::byte> pa(x.brickBytes()), pb(y.brickBytes());
    const size_t vb = bytesOf(x.type);
    const uint32_t B = x.brickSize;
    for (uint32_t l = 0; l < x.levels.size(); ++l) {
        const auto ka = a.storedBricks(l), kb = b.storedBricks(l);
        if (ka != kb) return "level " + std::to_string(l) + ": stored brick sets differ";
        for (const BrickKey& k : ka) {
            const std::string where = "brick " + std::to_string(l) + "/" + std::to_string(k.x) + "," +
                                      std::to_string(k.y) + "," + std::to_string(k.z);
            a.read(k, pa);
            b.read(k, pb);
            // The first voxel that differs, by its level's voxel coordinates.
            for (size_t i = 0; i < pa.size(); i += vb)
                if (std::memcmp(pa.data() + i, pb.data() + i, vb) != 0) {
                    const size_t v = i / vb;
                    const uint64_t vx = uint64_t(k.x) * B + v % B, vy = uint64_t(k.y) * B + v / B % B,
                                   vz = uint64_t(k.z) * B + v / (size_t(B) * B);
                    return where + ": voxel " + std::to_string(vx) + "," + std::to_string(vy) + "," + std::to_string(vz) +
                           " of level " + std::to_string(l) + " differs (" + num(valueAt(x.type, pa.data(), v)) +
                           " against " + num(valueAt(x.type, pb.data(), v)) + ")";
                }
            const auto sa = a.stats(k), sb = b.stats(k);
            if (sa->min != sb->min || sa->max != sb->max) return where + ": min/max statistics differ";
            if (sa->histogram != sb->histogram) return where + ": histograms differ";
            if (sa->checksum != sb->checksum) return where + ": checksums differ";
        }
    }
    return std::nullopt;
}

Vec3d Store::voxelToWorld(uint32_t level, const Vec3d& ijk) const {
    const StoreInfo& info = impl_->info;
    const double s = double(1u << level);
    Vec3d w;
    for (int r = 0; r < 3; ++r) {
        w[r] = info.origin[r];
        for (int a = 0; a < 3; ++a) w[r] += info.axes[a][r] * info.spacing[a] * (s * ijk[a] + (s - 1) / 2);
    }
    return w;
}

}  // namespace svi::sparse
