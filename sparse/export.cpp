#include "sparse/export.h"

#include <openvdb/io/Archive.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <vector>

#include "sparse/atomic_file.h"
#include "sparse/errors.h"
#include "sparse/store_format.h"

namespace svi::sparse {

namespace {

/// OpenVDB's Archive writes a seekable file (grid offsets in the header, so
/// readers can load one grid) to any ostream; io::File would need a path,
/// and the output has none until it is complete.
class SeekableArchive : public openvdb::io::Archive {
public:
    void writeTo(std::ostream& os, const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta) const {
        write(os, grids, /*seekable=*/true, meta);
    }
};

// What is written for a value: the options' map, the value range mapped
// to [0, 1], or the value itself (as float). Null where the values are
// written as stored (raw and NRRD without a map).
std::function<float(double)> valueMapOf(const StoreInfo& info, const ExportOptions& opt, bool toFloat) {
    if (opt.valueMap) return opt.valueMap;
    if (opt.normalize) {
        const double lo = info.valueRange[0], span = info.valueRange[1] - info.valueRange[0];
        const double scale = span > 0 ? 1.0 / span : 1.0;
        return [lo, scale](double v) { return float((v - lo) * scale); };
    }
    if (toFloat) return [](double v) { return float(v); };
    return {};
}

bool overlaps(const BrickKey& k, uint64_t B, const Region& r) {
    const uint64_t lo[3] = {k.x * B, k.y * B, k.z * B};
    for (int a = 0; a < 3; ++a)
        if (lo[a] + B <= r.origin[a] || lo[a] >= r.origin[a] + r.size[a]) return false;
    return true;
}

void checkBound(const std::string& what, uint64_t need, uint64_t bound) {
    if (need > bound)
        throw InputError("", "--memory",
                         what + " needs " + formatBytes(need) + " of working memory, but the bound is " +
                             formatBytes(bound) + "; raise --memory, or export a coarser --level or a --region");
}

ExportSummary writeVdb(const Store& store, std::ostream& os, const ExportOptions& opt, uint64_t bound) {
    const StoreInfo& info = store.info();
    const Region& r = opt.region;
    const uint64_t B = info.brickSize;
    std::vector<BrickKey> bricks;
    for (const auto& k : store.storedBricks(r.level))
        if (overlaps(k, B, r)) bricks.push_back(k);
    ExportSummary s;
    // A float per voxel of every stored brick, and an eighth more for the
    // tree above the leaves and their masks.
    s.heldBytes = uint64_t(bricks.size()) * B * B * B * 4 * 9 / 8 + info.brickBytes();
    checkBound("exporting " + std::to_string(bricks.size()) + " stored bricks as a float grid", s.heldBytes, bound);

    const auto map = valueMapOf(info, opt, true);
    const float background = map(info.background);
    auto grid = openvdb::FloatGrid::create(background);
    grid->setName(opt.gridName);
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    // Level voxel (i,j,k) sits where Store::voxelToWorld puts it.
    grid->setTransform(format::gridTransform(info.spacing, info.origin, info.axes, double(1u << r.level)));
    grid->insertMeta("svi:level", openvdb::Int32Metadata(int32_t(r.level)));
    grid->insertMeta("svi:normalized", openvdb::BoolMetadata(opt.normalize));
    if (!opt.valueMeaning.empty()) grid->insertMeta("svi:values", openvdb::StringMetadata(opt.valueMeaning));

    auto acc = grid->getAccessor();
    std::vector<std::byte> brick(info.brickBytes());
    for (const auto& k : bricks) {
        store.read(k, brick);
        const uint64_t b0[3] = {k.x * B, k.y * B, k.z * B};
        uint64_t lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::max(b0[a], r.origin[a]);
            hi[a] = std::min(b0[a] + B, r.origin[a] + r.size[a]);
        }
        for (uint64_t z = lo[2]; z < hi[2]; ++z)
            for (uint64_t y = lo[1]; y < hi[1]; ++y)
                for (uint64_t x = lo[0]; x < hi[0]; ++x) {
                    const uint64_t i = ((z - b0[2]) * B + (y - b0[1])) * B + (x - b0[0]);
                    const double v = valueAt(info.type, brick.data(), i);
                    if (v == info.background) continue;  // background stays inactive: the grid is as sparse as the store
                    const float out = map(v);
                    if (opt.valueMap && out == background) continue;  // e.g. invisible under the transfer function
                    acc.setValueOn(openvdb::Coord(int(x), int(y), int(z)), out);
                }
    }
    s.activeVoxels = grid->activeVoxelCount();
    openvdb::MetaMap meta;
    meta.insertMeta("creator", openvdb::StringMetadata("svi export"));
    SeekableArchive().writeTo(os, openvdb::GridCPtrVec{grid}, meta);
    s.type = "f32";
    return s;
}

std::string nrrdType(ValueType t) {
    switch (t) {
    case ValueType::U8: return "uint8";
    case ValueType::I8: return "int8";
    case ValueType::U16: return "uint16";
    case ValueType::I16: return "int16";
    case ValueType::U32: return "uint32";
    case ValueType::I32: return "int32";
    case ValueType::F32: return "float";
    case ValueType::F64: return "double";
    }
    return "";
}

/// NRRD header: sizes, the world step of each index axis and the first
/// voxel's centre, in RAS when the store knows its frame.
std::string nrrdHeader(const Store& store, const Region& r, const std::string& type) {
    const StoreInfo& info = store.info();
    std::ostringstream h;
    h.precision(17);
    h << "NRRD0004\n# written by svi export\ntype: " << type << "\ndimension: 3\n";
    if (info.worldFrame == "RAS") h << "space: right-anterior-superior\n";
    else h << "space dimension: 3\n";
    h << "sizes: " << r.size[0] << " " << r.size[1] << " " << r.size[2] << "\nspace directions:";
    const double scale = double(1u << r.level);
    for (int a = 0; a < 3; ++a)
        h << " (" << info.axes[a][0] * info.spacing[a] * scale << "," << info.axes[a][1] * info.spacing[a] * scale << ","
          << info.axes[a][2] * info.spacing[a] * scale << ")";
    const Vec3d o = store.voxelToWorld(r.level, {double(r.origin[0]), double(r.origin[1]), double(r.origin[2])});
    h << "\nspace origin: (" << o[0] << "," << o[1] << "," << o[2] << ")\n";
    h << "kinds: domain domain domain\nendian: little\nencoding: raw\n\n";
    return h.str();
}

/// Raw voxels of the region, x fastest, one brick layer of z at a time.
ExportSummary writeVoxels(const Store& store, std::ostream& os, ExportFormat format, const ExportOptions& opt,
                          uint64_t bound) {
    const StoreInfo& info = store.info();
    const Region& r = opt.region;
    const uint64_t B = info.brickSize;
    const auto map = valueMapOf(info, opt, false);
    const size_t inBytes = bytesOf(info.type), outBytes = map ? 4 : inBytes;
    ExportSummary s;
    s.type = map ? "f32" : std::string(nameOf(info.type));
    const uint64_t slice = r.size[0] * r.size[1];
    s.heldBytes = slice * B * (inBytes + (map ? 4 : 0)) + info.brickBytes();
    checkBound("exporting " + std::to_string(r.size[0]) + "x" + std::to_string(r.size[1]) + " slices a brick layer at a time",
               s.heldBytes, bound);
    if (format == ExportFormat::Nrrd) os << nrrdHeader(store, r, map ? "float" : nrrdType(info.type));
    std::vector<std::byte> layer, converted;
    for (uint64_t z = r.origin[2]; z < r.origin[2] + r.size[2];) {
        // Slabs end on brick boundaries so each brick is decoded once.
        const uint64_t end = std::min((z / B + 1) * B, r.origin[2] + r.size[2]);
        Region slab{r.level, {r.origin[0], r.origin[1], z}, {r.size[0], r.size[1], end - z}};
        layer.resize(voxelCount(slab.size) * inBytes);
        readRegion(store, slab, layer);
        const std::byte* out = layer.data();
        if (map) {
            converted.resize(voxelCount(slab.size) * 4);
            for (size_t i = 0; i < voxelCount(slab.size); ++i) {
                const float f = map(valueAt(info.type, layer.data(), i));
                std::memcpy(converted.data() + i * 4, &f, 4);
            }
            out = converted.data();
        }
        os.write(reinterpret_cast<const char*>(out), std::streamsize(voxelCount(slab.size) * outBytes));
        z = end;
    }
    return s;
}

}  // namespace

ExportFormat exportFormatFor(const std::string& path, const std::string& forced) {
    std::string f = forced;
    if (f.empty()) {
        f = std::filesystem::path(path).extension().string();
        if (!f.empty()) f = f.substr(1);
        std::transform(f.begin(), f.end(), f.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    }
    if (f == "vdb") return ExportFormat::Vdb;
    if (f == "raw") return ExportFormat::Raw;
    if (f == "nrrd") return ExportFormat::Nrrd;
    throw InputError(path, "format",
                     forced.empty() ? "cannot tell the format from the extension; name a .vdb, .raw or .nrrd file, or "
                                      "give --format vdb|raw|nrrd"
                                    : "unknown format '" + forced + "'; known: vdb, raw, nrrd");
}

ExportSummary exportStore(const Store& store, const std::string& path, ExportFormat format, const ExportOptions& opt) {
    format::initialize();
    checkRegion(store.info(), opt.region, store.path(), "region");
    const uint64_t bound = opt.memoryBytes ? opt.memoryBytes : physicalMemoryBytes() / 4;
    ExportSummary s;
    try {
        AtomicFile file(path);
        s = format == ExportFormat::Vdb ? writeVdb(store, file.stream(), opt, bound)
                                        : writeVoxels(store, file.stream(), format, opt, bound);
        file.commit();
    } catch (const std::ios_base::failure&) {
        throw IoError("writing " + path + " failed: " + std::strerror(errno));
    }
    s.dims = opt.region.size;
    s.fileBytes = std::filesystem::file_size(path);
    return s;
}

}  // namespace svi::sparse
