#include "sparse/store_format.h"

#include <zlib.h>

#include <bit>
#include <cstring>
#include <mutex>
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

uint32_t checksum(const void* data, size_t bytes) { return checksumAppend(uint32_t(crc32(0L, Z_NULL, 0)), data, bytes); }

uint32_t checksumAppend(uint32_t start, const void* data, size_t bytes) {
    uLong crc = start;
    const auto* p = static_cast<const Bytef*>(data);
    // zlib's length is a uInt: feed large payloads in pieces.
    while (bytes > 0) {
        uInt n = uInt(std::min<size_t>(bytes, 1u << 30));
        crc = crc32(crc, p, n);
        p += n;
        bytes -= n;
    }
    return uint32_t(crc);
}

}  // namespace svi::sparse::format
