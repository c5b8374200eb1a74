// Store reader: validates a store in steps (OpenVDB file, svi format tag and
// version, geometry fields, brick table) and decodes bricks on demand from
// delay-loaded chunk grids.
#include "sparse/store.h"

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <malloc.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <list>
#include <mutex>
#include <unordered_map>
#include <unordered_set>

#include "sparse/errors.h"
#include "sparse/store_format.h"

namespace svi::sparse {

namespace {

/// Address ranges of this process's mappings of the file (OpenVDB maps the
/// whole file for delayed loading), found by device and inode in /proc/self/maps.
std::vector<std::pair<uintptr_t, size_t>> fileMappings(const std::string& path) {
    std::vector<std::pair<uintptr_t, size_t>> out;
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) return out;
    std::ifstream maps("/proc/self/maps");
    std::string line;
    while (std::getline(maps, line)) {
        unsigned long lo = 0, hi = 0, off = 0, inode = 0;
        unsigned major = 0, minor = 0;
        char perms[8] = {};
        if (std::sscanf(line.c_str(), "%lx-%lx %7s %lx %x:%x %lu", &lo, &hi, perms, &off, &major, &minor, &inode) != 7)
            continue;
        if (inode == st.st_ino && makedev(major, minor) == st.st_dev) out.emplace_back(uintptr_t(lo), size_t(hi - lo));
    }
    return out;
}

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

/// Returns the bytes of leaves this call loaded (delayed loading).
template <class T, class GridT>
uint64_t decode(const GridT& grid, const StoreInfo& info, const BrickKey& key, T* out) {
    uint64_t loaded = 0;
    using LeafT = typename GridT::TreeType::LeafNodeType;
    constexpr uint32_t D = LeafT::DIM;  // OpenVDB leaves store z fastest: offset = x*64 + y*8 + z
    const uint32_t B = info.brickSize;
    const Dims& dims = info.levels[key.level].dims;
    std::fill(out, out + size_t(B) * B * B, T(info.background));
    const auto& tree = grid.tree();
    for (uint32_t lz = 0; lz < B; lz += D)
        for (uint32_t ly = 0; ly < B; ly += D)
            for (uint32_t lx = 0; lx < B; lx += D) {
                const openvdb::Coord origin(int(key.x * B + lx), int(key.y * B + ly), int(key.z * B + lz));
                const LeafT* leaf = tree.probeConstLeaf(origin);
                if (!leaf) continue;
                if (leaf->buffer().isOutOfCore()) loaded += LeafT::SIZE * sizeof(typename LeafT::ValueType);
                // buffer().data() loads a delay-loaded leaf once; per-voxel
                // getValue would test for that on every voxel.
                const auto* v = leaf->buffer().data();
                const uint32_t nx = uint32_t(std::min<uint64_t>(D, dims[0] - uint64_t(origin.x())));
                const uint32_t ny = uint32_t(std::min<uint64_t>(D, dims[1] - uint64_t(origin.y())));
                const uint32_t nz = uint32_t(std::min<uint64_t>(D, dims[2] - uint64_t(origin.z())));
                for (uint32_t k = 0; k < nz; ++k)
                    for (uint32_t j = 0; j < ny; ++j) {
                        T* row = out + (size_t(lz + k) * B + (ly + j)) * B + lx;
                        for (uint32_t i = 0; i < nx; ++i) row[i] = T(v[i * D * D + j * D + k]);
                    }
            }
    return loaded;
}

}  // namespace

int StoreInfo::histogramBin(double v) const {
    const double span = valueRange[1] - valueRange[0];
    if (!(span > 0)) return 0;
    return std::clamp(int((v - valueRange[0]) / span * kHistogramBins), 0, kHistogramBins - 1);
}

struct Store::Impl {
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
    }

    std::string path;
    StoreInfo info;
    uint32_t chunkBricks = 16;
    std::vector<format::BrickRecord> records;
    std::unordered_map<uint64_t, size_t> byKey;
    std::unordered_map<std::string, format::ChunkRecord> chunks;

    mutable std::mutex mutex;  // io::File and the chunk cache are not thread-safe
    std::unique_ptr<openvdb::io::File> file;
    struct OpenChunk {
        std::string name;
        openvdb::GridBase::Ptr grid;
        uint64_t bytes = 0;  // topology at open + leaves loaded since
    };
    mutable std::list<OpenChunk> open;  // most recent first
    mutable ReaderCacheStats cache{kDefaultReaderCacheBytes};
    mutable std::unordered_set<std::string> verified;  // chunk grids whose checksum passed
    std::vector<std::pair<uintptr_t, size_t>> mappings;

    OpenChunk& chunk(const std::string& name) const {
        for (auto it = open.begin(); it != open.end(); ++it)
            if (it->name == name) {
                open.splice(open.begin(), open, it);
                return open.front();
            }
        // The whole chunk body is checked once per process: re-opening a
        // dropped chunk then parses only its topology and the leaves a read
        // touches (through OpenVDB's mapping of the file), instead of
        // re-reading every byte. The store is read-only while open.
        const bool first = verified.insert(name).second;
        if (first) {
            try {
                verify(name);
            } catch (...) {
                verified.erase(name);
                throw;
            }
        }
        openvdb::GridBase::Ptr g;
        try {
            g = file->readGrid(name);
        } catch (const openvdb::Exception& e) {
            throw CorruptBrick(path + ": chunk grid " + name + " cannot be read: " + e.what());
        }
        cache.chunksOpened++;
        if (first) cache.bytesRead += chunks.at(name).bytes;
        const uint64_t topology = g->memUsage();
        cache.bytes += topology;
        open.push_front({name, g, topology});
        return open.front();
    }

    /// Drops least recently used chunks until the cache holds at most its limit.
    void trim() const {
        bool dropped = false;
        while (!open.empty() && cache.bytes > cache.limitBytes) {
            cache.bytes -= open.back().bytes;
            open.pop_back();
            cache.chunksDropped++;
            dropped = true;
        }
        if (!dropped) return;
        // The leaves are freed; hand the heap pages back and unmap our view of
        // the file pages read meanwhile (they stay in the page cache, outside
        // this process's resident set; a later read faults them back in).
        ::malloc_trim(0);
        for (const auto& [addr, len] : mappings) ::madvise(reinterpret_cast<void*>(addr), len, MADV_DONTNEED);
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
    // Step 1: an OpenVDB file at all. Never copy the file on open (the
    // default copies files below 500 MB so they may be overwritten meanwhile).
    try {
        impl->file->setCopyMaxBytes(0);
        impl->file->open(/*delayLoad=*/true);
    } catch (const openvdb::Exception& e) {
        throw InputError(path, "", std::string("not a readable OpenVDB file: ") + e.what());
    }
    // Step 2: an svi store of a version we read.
    auto meta = impl->file->getMetadata();
    auto tag = (*meta)[format::kFormat];
    if (!tag || tag->str() != format::kFormatName)
        throw InputError(path, format::kFormat, "not an svi store (an OpenVDB file without svi metadata; convert it with 'svi convert')");
    const int version = requireMeta<openvdb::Int32Metadata, int32_t>(*meta, path, format::kVersion);
    if (version != int(kStoreFormatVersion))
        throw InputError(path, format::kVersion, "store format version " + std::to_string(version) +
                                                      " is not supported (this svi reads version " +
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
    validate(VolumeInfo{info.dims, info.type, info.spacing, info.origin, "", ""}, path);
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
    } catch (const openvdb::Exception& e) {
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
    impl->mappings = fileMappings(path);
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
    auto fill = [&](auto tag) {
        using T = decltype(tag);
        T* p = reinterpret_cast<T*>(out.data());
        std::fill(p, p + out.size() / sizeof(T), T(info.background));
    };
    auto dispatch = [&](auto&& f) {
        switch (info.type) {
        case ValueType::U8: return f(uint8_t{});
        case ValueType::I8: return f(int8_t{});
        case ValueType::U16: return f(uint16_t{});
        case ValueType::I16: return f(int16_t{});
        case ValueType::U32: return f(uint32_t{});
        case ValueType::I32: return f(int32_t{});
        case ValueType::F32: return f(float{});
        case ValueType::F64: return f(double{});
        }
        return f(uint8_t{});  // unreachable: parseValueType admits only the cases above
    };
    if (it == impl_->byKey.end()) { dispatch(fill); return; }

    const auto& rec = impl_->records[it->second];
    const std::string name =
        format::chunkGridName(key.level, key.x / impl_->chunkBricks, key.y / impl_->chunkBricks, key.z);
    std::lock_guard lock(impl_->mutex);
    auto& open = impl_->chunk(name);
    auto grid = open.grid;
    struct Trim {  // also when decoding throws
        const Impl& impl;
        ~Trim() {
            impl.trim();
            impl.cache.peakBytes = std::max(impl.cache.peakBytes, impl.cache.bytes);
        }
    } trimAfter{*impl_};
    try {
        uint64_t loaded = dispatch([&](auto tag) -> uint64_t {
            using T = decltype(tag);
            T* p = reinterpret_cast<T*>(out.data());
            if (auto g = openvdb::GridBase::grid<openvdb::Int32Grid>(grid)) return decode<T>(*g, info, key, p);
            if (auto g = openvdb::GridBase::grid<openvdb::Int64Grid>(grid)) return decode<T>(*g, info, key, p);
            if (auto g = openvdb::GridBase::grid<openvdb::FloatGrid>(grid)) return decode<T>(*g, info, key, p);
            if (auto g = openvdb::GridBase::grid<openvdb::DoubleGrid>(grid)) return decode<T>(*g, info, key, p);
            throw CorruptBrick(impl_->path + ": chunk grid " + name + " has unexpected type " + grid->type());
        });
        open.bytes += loaded;
        impl_->cache.bytes += loaded;
    } catch (const openvdb::Exception& e) {
        throw CorruptBrick(impl_->path + ": brick " + std::to_string(key.level) + "/" + std::to_string(key.x) + "," +
                           std::to_string(key.y) + "," + std::to_string(key.z) + " cannot be decoded: " + e.what());
    }
    if (format::checksum(out.data(), out.size()) != rec.stats.checksum)
        throw CorruptBrick(impl_->path + ": brick " + std::to_string(key.level) + "/" + std::to_string(key.x) + "," +
                           std::to_string(key.y) + "," + std::to_string(key.z) + " fails its checksum");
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

std::optional<std::string> firstDifference(const Store& a, const Store& b) {
    const StoreInfo &x = a.info(), &y = b.info();
    if (x.dims != y.dims) return "dims differ";
    if (x.type != y.type) return "value types differ";
    if (x.spacing != y.spacing || x.origin != y.origin) return "spacing or origin differ";
    if (x.brickSize != y.brickSize) return "brick sizes differ";
    if (x.background != y.background) return "backgrounds differ";
    if (x.valueRange != y.valueRange) return "value ranges differ";
    std::vector<std::byte> pa(x.brickBytes()), pb(y.brickBytes());
    for (uint32_t l = 0; l < x.levels.size(); ++l) {
        const auto ka = a.storedBricks(l), kb = b.storedBricks(l);
        if (ka != kb) return "level " + std::to_string(l) + ": stored brick sets differ";
        for (const BrickKey& k : ka) {
            const std::string where = "brick " + std::to_string(l) + "/" + std::to_string(k.x) + "," +
                                      std::to_string(k.y) + "," + std::to_string(k.z);
            const auto sa = a.stats(k), sb = b.stats(k);
            if (sa->min != sb->min || sa->max != sb->max || sa->histogram != sb->histogram || sa->checksum != sb->checksum)
                return where + ": statistics differ";
            a.read(k, pa);
            b.read(k, pb);
            if (pa != pb) return where + ": voxels differ";
        }
    }
    return std::nullopt;
}

Vec3d Store::voxelToWorld(uint32_t level, const Vec3d& ijk) const {
    const StoreInfo& info = impl_->info;
    const double s = double(1u << level);
    Vec3d w;
    for (int a = 0; a < 3; ++a) w[a] = info.origin[a] + info.spacing[a] * (s * ijk[a] + (s - 1) / 2);
    return w;
}

}  // namespace svi::sparse
