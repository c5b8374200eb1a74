#include "sparse/store_format.h"

#include <zlib.h>

#include <bit>
#include <cstring>
#include <mutex>
#include <sstream>

#include "sparse/errors.h"

namespace svi::sparse::format {

namespace {
constexpr char kTableMagic[8] = {'S', 'V', 'I', 'B', 'R', 'I', 'C', 'K'};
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

openvdb::Metadata::Ptr BrickTableMetadata::copy() const {
    auto m = std::make_shared<BrickTableMetadata>();
    m->records = records;
    return m;
}

void BrickTableMetadata::copy(const openvdb::Metadata& other) {
    const auto* o = dynamic_cast<const BrickTableMetadata*>(&other);
    if (!o) OPENVDB_THROW(openvdb::TypeError, "incompatible metadata type");
    records = o->records;
}

std::string BrickTableMetadata::str() const {
    return std::to_string(records.size()) + " brick records";
}

openvdb::Index32 BrickTableMetadata::size() const {
    return openvdb::Index32(kTableHeaderBytes + records.size() * kBrickRecordBytes);
}

void BrickTableMetadata::writeValue(std::ostream& os) const {
    std::string out;
    out.reserve(size());
    out.append(kTableMagic, 8);
    put<uint32_t>(out, kTableVersion);
    put<uint64_t>(out, records.size());
    for (const auto& r : records) {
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
    os.write(out.data(), std::streamsize(out.size()));
}

void BrickTableMetadata::readValue(std::istream& is, openvdb::Index32 numBytes) {
    // Validate in steps (size, magic, version, count) before trusting any field.
    if (numBytes < kTableHeaderBytes) OPENVDB_THROW(openvdb::IoError, "brick table: too short");
    std::string buf(numBytes, '\0');
    is.read(buf.data(), numBytes);
    if (!is) OPENVDB_THROW(openvdb::IoError, "brick table: truncated");
    const char* p = buf.data();
    if (std::memcmp(p, kTableMagic, 8) != 0) OPENVDB_THROW(openvdb::IoError, "brick table: bad magic");
    p += 8;
    uint32_t version = get<uint32_t>(p);
    if (version != kTableVersion)
        OPENVDB_THROW(openvdb::IoError, "brick table: unsupported version " + std::to_string(version));
    uint64_t count = get<uint64_t>(p);
    if (count != (numBytes - kTableHeaderBytes) / kBrickRecordBytes ||
        kTableHeaderBytes + count * kBrickRecordBytes != numBytes)
        OPENVDB_THROW(openvdb::IoError, "brick table: record count does not match its size");
    records.resize(count);
    for (auto& r : records) {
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
}

void initialize() {
    static std::once_flag once;
    std::call_once(once, [] {
        openvdb::initialize();
        if (!openvdb::Metadata::isRegisteredType(BrickTableMetadata::kTypeName))
            openvdb::Metadata::registerType(BrickTableMetadata::kTypeName, &BrickTableMetadata::create);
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

uint32_t checksum(const void* data, size_t bytes) {
    uLong crc = crc32(0L, Z_NULL, 0);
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
