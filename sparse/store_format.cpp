#include "sparse/store_format.h"

#include <libdeflate.h>

#include <bit>
#include <cctype>
#include <cstring>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>

#include "sparse/errors.h"

namespace svi::sparse::format {

namespace {
constexpr char kTableMagic[8] = {'S', 'V', 'I', 'I', 'N', 'D', 'E', 'X'};
constexpr uint32_t kTableVersion = 1;
constexpr size_t kTableHeaderBytes = 8 + 4 + 8;

template <class T>
void put(std::string& out, T v) {
    static_assert(std::endian::native == std::endian::little, "store I/O assumes a little-endian host");
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
}
template <class T>
T get(const char*& p) {
    T v;
    std::memcpy(&v, p, sizeof v);
    p += sizeof v;
    return v;
}
}  // namespace

std::string chunkGridName(uint32_t level, uint32_t cx, uint32_t cy, uint32_t cz) {
    return "L" + std::to_string(level) + "." + std::to_string(cx) + "." + std::to_string(cy) + "." +
           std::to_string(cz);
}

openvdb::Metadata::Ptr IndexTableMetadata::copy() const {
    auto m = std::make_shared<IndexTableMetadata>();
    m->bricks = bricks;
    m->chunks = chunks;
    return m;
}

void IndexTableMetadata::copy(const openvdb::Metadata& other) {
    const auto* o = dynamic_cast<const IndexTableMetadata*>(&other);
    if (!o) OPENVDB_THROW(openvdb::TypeError, "incompatible metadata type");
    bricks = o->bricks;
    chunks = o->chunks;
}

std::string IndexTableMetadata::str() const {
    return std::to_string(bricks.size()) + " brick records, " + std::to_string(chunks.size()) + " chunk records";
}

openvdb::Index32 IndexTableMetadata::size() const {
    return openvdb::Index32(kTableHeaderBytes + bricks.size() * kBrickRecordBytes + 8 + chunks.size() * kChunkRecordBytes);
}

void IndexTableMetadata::writeValue(std::ostream& os) const {
    std::string out;
    out.reserve(size());
    out.append(kTableMagic, 8);
    put<uint32_t>(out, kTableVersion);
    put<uint64_t>(out, bricks.size());
    for (const auto& r : bricks) {
        put<uint32_t>(out, r.key.level);
        put<uint32_t>(out, r.key.x);
        put<uint32_t>(out, r.key.y);
        put<uint32_t>(out, r.key.z);
        put<double>(out, r.stats.min);
        put<double>(out, r.stats.max);
        put<uint32_t>(out, r.stats.checksum);
        put<uint32_t>(out, 0);
        for (uint32_t h : r.stats.histogram) put<uint32_t>(out, h);
    }
    put<uint64_t>(out, chunks.size());
    for (const auto& c : chunks) {
        put<uint32_t>(out, c.level);
        put<uint32_t>(out, c.cx);
        put<uint32_t>(out, c.cy);
        put<uint32_t>(out, c.cz);
        put<uint64_t>(out, c.offset);
        put<uint64_t>(out, c.bytes);
        put<uint32_t>(out, c.crc);
        put<uint32_t>(out, 0);
    }
    os.write(out.data(), std::streamsize(out.size()));
}

void IndexTableMetadata::readValue(std::istream& is, openvdb::Index32 numBytes) {
    // Validate in steps (size, magic, version, counts) before trusting any field.
    if (numBytes < kTableHeaderBytes + 8) OPENVDB_THROW(openvdb::IoError, "index table: too short");
    std::string buf(numBytes, '\0');
    is.read(buf.data(), numBytes);
    if (!is) OPENVDB_THROW(openvdb::IoError, "index table: truncated");
    const char* p = buf.data();
    const char* end = p + numBytes;
    if (std::memcmp(p, kTableMagic, 8) != 0) OPENVDB_THROW(openvdb::IoError, "index table: bad magic");
    p += 8;
    const uint32_t version = get<uint32_t>(p);
    if (version != kTableVersion)
        OPENVDB_THROW(openvdb::IoError, "index table: unsupported version " + std::to_string(version));
    const uint64_t nb = get<uint64_t>(p);
    if (nb > uint64_t(end - p) / kBrickRecordBytes) OPENVDB_THROW(openvdb::IoError, "index table: brick count exceeds its size");
    bricks.resize(nb);
    for (auto& r : bricks) {
        r.key.level = get<uint32_t>(p);
        r.key.x = get<uint32_t>(p);
        r.key.y = get<uint32_t>(p);
        r.key.z = get<uint32_t>(p);
        r.stats.min = get<double>(p);
        r.stats.max = get<double>(p);
        r.stats.checksum = get<uint32_t>(p);
        (void)get<uint32_t>(p);
        for (auto& h : r.stats.histogram) h = get<uint32_t>(p);
    }
    if (end - p < 8) OPENVDB_THROW(openvdb::IoError, "index table: chunk count missing");
    const uint64_t nc = get<uint64_t>(p);
    if (nc * kChunkRecordBytes != uint64_t(end - p)) OPENVDB_THROW(openvdb::IoError, "index table: chunk count does not match its size");
    chunks.resize(nc);
    for (auto& c : chunks) {
        c.level = get<uint32_t>(p);
        c.cx = get<uint32_t>(p);
        c.cy = get<uint32_t>(p);
        c.cz = get<uint32_t>(p);
        c.offset = get<uint64_t>(p);
        c.bytes = get<uint64_t>(p);
        c.crc = get<uint32_t>(p);
        (void)get<uint32_t>(p);
    }
}

void initialize() {
    static std::once_flag once;
    std::call_once(once, [] {
        openvdb::initialize();
        if (!openvdb::Metadata::isRegisteredType(IndexTableMetadata::kTypeName))
            openvdb::Metadata::registerType(IndexTableMetadata::kTypeName, &IndexTableMetadata::create);
    });
}

Dims levelDims(const Dims& dims, uint32_t level) {
    Dims d = dims;
    for (uint32_t l = 0; l < level; ++l)
        for (auto& v : d) v = (v + 1) / 2;
    return d;
}

uint32_t levelCount(const Dims& dims, uint32_t brickSize) {
    uint32_t levels = 1;
    Dims d = dims;
    while (d[0] > brickSize || d[1] > brickSize || d[2] > brickSize) {
        for (auto& v : d) v = (v + 1) / 2;
        ++levels;
    }
    return levels;
}

// CRC-32 (the zlib/gzip polynomial) through libdeflate, which computes the
// same values as zlib's crc32 several times faster.
uint32_t checksum(const void* data, size_t bytes) { return checksumAppend(0, data, bytes); }

uint32_t checksumAppend(uint32_t start, const void* data, size_t bytes) { return libdeflate_crc32(start, data, bytes); }

namespace {

// The registered metadata types whose value has a size of its own: they read
// the bytes declared. Every other registered type (a number, vector or matrix)
// reads its fixed size, whatever the declared one.
const std::set<std::string> kVariableSizeTypes = {"string", "__delayedload", IndexTableMetadata::kTypeName};

// Reads the file the way OpenVDB's Archive, MetaMap and GridDescriptor do,
// checking each length against the bytes left before it is trusted.
class VdbHeaderWalker {
public:
    explicit VdbHeaderWalker(const std::string& path) : path_(path), in_(path, std::ios::binary) {
        if (!in_) throw InputError(path, "header", "cannot open");
        in_.seekg(0, std::ios::end);
        size_ = uint64_t(std::max<std::streamoff>(in_.tellg(), 0));
        in_.seekg(0);
    }

    void walk(bool stream) {
        if (get<int64_t>("magic number") != openvdb::OPENVDB_MAGIC)
            fail("not an OpenVDB file (no VDB magic number)");
        const uint32_t version = get<uint32_t>("file format version");
        // Older formats lay the header out differently (OpenVDB 2.x and
        // before, 2013), newer ones are unknown here: neither can be walked.
        if (version < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION || version > openvdb::OPENVDB_FILE_VERSION)
            fail("OpenVDB file format " + std::to_string(version) + " is not supported (svi reads " +
                 std::to_string(openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) + " to " +
                 std::to_string(openvdb::OPENVDB_FILE_VERSION) + ")");
        skip(8, "library version");
        const bool offsets = get<char>("grid offsets flag") != 0;
        if (!stream && !offsets) fail("the file has no grid offsets (not written by io::File)");
        // The uuid, read as text by operator>>, which skips whitespace before
        // each character; a malformed one fails the stream and OpenVDB reads
        // nothing further.
        for (int i = 0; i < 16; ++i) {
            if (!hexDigit() || !hexDigit()) return;
            if ((i == 3 || i == 5 || i == 7 || i == 9) && nextNonSpace() != '-') return;
        }
        metaMap(size_, "file metadata");
        const int32_t grids = get<int32_t>("grid count");
        // io::Stream reserves the count before reading any descriptor.
        if (grids < 0 || uint64_t(grids) > (size_ - pos_) / 40)
            fail("grid count " + std::to_string(grids) + " exceeds what the file can hold");
        for (int32_t g = 0; g < grids; ++g) {
            string("grid name", size_);
            string("grid type", size_);
            string("grid instance parent", size_);
            const int64_t gridPos = get<int64_t>("grid offset");
            skip(8, "grid block offset");
            const int64_t endPos = get<int64_t>("grid end offset");
            // A grid follows its descriptor: offsets only move forward, so the walk ends.
            const bool placed = offsets && gridPos >= int64_t(pos_) && endPos > gridPos && uint64_t(endPos) <= size_;
            if (offsets && !placed) fail("grid offsets lie outside the file");
            // io::File reads a grid at its offset, io::Stream right after its
            // descriptor; either way the grid's own metadata comes first.
            if (!stream) pos_ = uint64_t(gridPos);
            const uint64_t end = placed ? uint64_t(endPos) : size_;
            skip(4, "grid compression", end);
            metaMap(end, "grid metadata");
            string("grid transform type", end);
            // The next descriptor: io::File seeks to the end offset; a stream
            // continues after the grid's buffers, which end there too when
            // the offsets are written, and otherwise only OpenVDB can find.
            if (!placed) return;
            pos_ = uint64_t(endPos);
        }
    }

private:
    [[noreturn]] void fail(const std::string& what) const { throw InputError(path_, "header", what); }

    template <class T>
    T get(const char* what) {
        static_assert(std::endian::native == std::endian::little, "OpenVDB files are read on little-endian hosts");
        if (size_ - pos_ < sizeof(T)) fail(std::string("the file ends inside the ") + what);
        T v{};
        if (pos_ != streamPos_) in_.seekg(std::streamoff(pos_));  // skipped bytes: a seek; else read on
        in_.read(reinterpret_cast<char*>(&v), sizeof v);
        if (!in_) fail(std::string("cannot read the ") + what);
        pos_ += sizeof v;
        streamPos_ = pos_;
        return v;
    }
    void skip(uint64_t n, const std::string& what, uint64_t end = UINT64_MAX) {
        end = std::min(end, size_);
        if (pos_ > end || n > end - pos_)
            fail(what + " declares " + std::to_string(n) + " bytes, but " +
                 std::to_string(pos_ > end ? 0 : end - pos_) + " are left");
        pos_ += n;
    }
    void string(const std::string& what, uint64_t end) { skip(get<uint32_t>(what.c_str()), what, end); }
    std::string readString(const std::string& what, uint64_t end) {
        const uint64_t at = pos_;
        string(what, end);
        std::string text(size_t(pos_ - at - 4), '\0');
        in_.seekg(std::streamoff(at + 4));
        in_.read(text.data(), std::streamsize(text.size()));
        if (!in_) fail("cannot read the " + what);
        streamPos_ = pos_;
        return text;
    }
    void metaMap(uint64_t end, const std::string& what) {
        const uint32_t count = get<uint32_t>(what.c_str());
        for (uint32_t i = 0; i < count; ++i) {  // each entry takes 12 bytes or more: bounded by the file
            string(what + " name", end);
            const std::string type = readString(what + " type", end);
            const uint32_t declared = get<uint32_t>(what.c_str());
            // MetaMap::readMeta: unknown types are skipped by their declared size.
            uint64_t bytes = declared;
            if (!kVariableSizeTypes.count(type) && openvdb::Metadata::isRegisteredType(type))
                bytes = openvdb::Metadata::createMetadata(type)->size();
            if (type == "__delayedload" && declared >= 4) {
                // It sizes two arrays by its leaf count before reading them;
                // every leaf has a 64-byte value mask in the topology that follows.
                const uint64_t at = pos_;
                const uint32_t leaves = get<uint32_t>("delayed-load leaf count");
                pos_ = at;
                if (leaves > (std::min(end, size_) - at) / 64)
                    fail(what + " delayed-load table declares " + std::to_string(leaves) + " leaves, more than the file can hold");
            }
            skip(bytes, what + " value", end);
        }
    }
    int nextNonSpace() {
        while (pos_ < size_) {
            const int c = get<char>("uuid");
            if (!std::isspace(static_cast<unsigned char>(c))) return c;
        }
        return -1;
    }
    bool hexDigit() { return std::isxdigit(nextNonSpace()) != 0; }

    std::string path_;
    std::ifstream in_;
    uint64_t size_ = 0, pos_ = 0, streamPos_ = 0;
};

}  // namespace

void checkVdbHeader(const std::string& path, bool stream) { VdbHeaderWalker(path).walk(stream); }

// OpenVDB's matrices act on row vectors (world = index * M), so row a holds
// the world step of index axis a.
openvdb::math::Transform::Ptr gridTransform(const Vec3d& spacing, const Vec3d& origin, const std::array<Vec3d, 3>& axes,
                                            double scale) {
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    for (int r = 0; r < 3; ++r) {
        double t = origin[r];
        for (int a = 0; a < 3; ++a) {
            m[a][r] = axes[a][r] * spacing[a] * scale;
            t += axes[a][r] * spacing[a] * (scale - 1) / 2;
        }
        m[3][r] = t;
    }
    return openvdb::math::Transform::createLinearTransform(m);
}

}  // namespace svi::sparse::format
