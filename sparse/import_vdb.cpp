// OpenVDB grids: one scalar grid of a .vdb file, densified slice by slice
// over its active-voxel bounding box. The sparse tree itself stays in memory
// (it is what a .vdb holds); only the dense slabs are produced on demand.
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetUtil.h>

#include <cstring>
#include <fstream>
#include <mutex>

#include "sparse/affine.h"
#include "sparse/byte_stream.h"
#include "sparse/errors.h"
#include "sparse/importers.h"
#include "sparse/store_format.h"

namespace svi::sparse {

namespace {

void initOpenVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

bool isScalarGrid(const openvdb::GridBase& g) {
    return g.isType<openvdb::FloatGrid>() || g.isType<openvdb::DoubleGrid>();
}

std::string scalarGridNames(const openvdb::GridPtrVec& grids) {
    std::string names;
    for (const auto& g : grids)
        if (g && isScalarGrid(*g)) names += (names.empty() ? "'" : ", '") + g->getName() + "'";
    return names.empty() ? "none" : names;
}

// The grid named `wanted`, or the first float/double one.
openvdb::GridBase::Ptr chooseGrid(const std::string& path, const openvdb::GridPtrVec& grids,
                                  const std::string& wanted) {
    for (const auto& g : grids) {
        if (!g) continue;
        if (wanted.empty() ? isScalarGrid(*g) : g->getName() == wanted) {
            if (!isScalarGrid(*g))
                throw InputError(path, "grid",
                                 "grid '" + wanted + "' has type '" + g->valueType() +
                                     "'; svi reads scalar float or double grids (scalar grids here: " +
                                     scalarGridNames(grids) + ")");
            return g;
        }
    }
    if (wanted.empty())
        throw InputError(path, "grid", "the file has no scalar float or double grid");
    throw InputError(path, "grid",
                     "no grid named '" + wanted + "' (scalar grids in the file: " +
                         scalarGridNames(grids) + ")");
}

// Index-to-world must be linear (any scale, rotation, shear and
// translation): VolumeInfo holds an affine map, and a frustum's perspective
// would be lost, misplacing the volume.
void checkTransform(const std::string& path, const std::string& grid, const openvdb::math::Transform& t) {
    if (!t.isLinear())
        throw InputError(path, "transform",
                         "grid '" + grid + "' has a " + t.baseMap()->type() +
                             " transform; svi reads grids with a linear (affine) transform only");
}

template <typename GridT>
class VdbSource final : public SlabSource {
public:
    using Value = typename GridT::ValueType;

    VdbSource(VolumeInfo info, typename GridT::Ptr grid, openvdb::CoordBBox box)
        : info_(std::move(info)), grid_(std::move(grid)), box_(box) {}

    const VolumeInfo& info() const override { return info_; }

    void readSlices(uint64_t count, std::span<std::byte> out) override {
        if (count > remainingSlices()) throw std::out_of_range("readSlices past the last slice");
        const uint64_t nx = info_.dims[0], ny = info_.dims[1];
        if (out.size() != count * nx * ny * sizeof(Value))
            throw std::invalid_argument("readSlices: buffer size does not match the slab");
        // An accessor caches the path to the last leaf, so walking x fastest
        // costs about one tree descent per leaf row rather than per voxel.
        auto acc = grid_->getConstAccessor();
        std::byte* dst = out.data();
        for (uint64_t k = 0; k < count; ++k) {
            const int z = box_.min().z() + int(slicesRead_ + k);
            for (uint64_t j = 0; j < ny; ++j) {
                const int y = box_.min().y() + int(j);
                for (uint64_t i = 0; i < nx; ++i) {
                    Value v = acc.getValue(openvdb::Coord(box_.min().x() + int(i), y, z));
                    std::memcpy(dst, &v, sizeof v);
                    dst += sizeof v;
                }
            }
        }
        slicesRead_ += count;
    }

private:
    VolumeInfo info_;
    typename GridT::Ptr grid_;
    openvdb::CoordBBox box_;
};

template <typename GridT>
std::unique_ptr<SlabSource> gridSource(const std::string& path, const ImportOptions& opts,
                                       typename GridT::Ptr grid) {
    // A level set is a signed distance, not a density: sdfToFogVolume maps it
    // to 0 outside, a 0..1 ramp across the inner half of the narrow band, and
    // 1 in the interior, which is what a volume renderer can show.
    if (grid->getGridClass() == openvdb::GRID_LEVEL_SET) openvdb::tools::sdfToFogVolume(*grid);

    const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
    if (box.empty()) throw InputError(path, "grid", "grid '" + grid->getName() + "' has no active voxels");
    checkTransform(path, grid->getName(), grid->transform());

    VolumeInfo info;
    info.sourcePath = path;
    info.sourceFormat = "vdb";
    info.type = std::is_same_v<typename GridT::ValueType, double> ? ValueType::F64 : ValueType::F32;
    const openvdb::Coord extent = box.dim();
    info.dims = {uint64_t(extent.x()), uint64_t(extent.y()), uint64_t(extent.z())};
    checkedVolumeBytes(info.dims, info.type, path, "grid");
    // OpenVDB's matrices act on row vectors (world = index * M): row a of
    // the 3x3 part is the world step of index axis a.
    const openvdb::Mat3d m = grid->transform().baseMap()->getAffineMap()->getMat4().getMat3();
    std::array<Vec3d, 3> columns{};
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) columns[size_t(a)][size_t(r)] = m(a, r);
    setAxesFromColumns(columns, info, path, "transform");
    const openvdb::Vec3d o = grid->indexToWorld(box.min());
    info.origin = {o.x(), o.y(), o.z()};
    finishInfo(info, opts, path, "transform");
    return std::make_unique<VdbSource<GridT>>(std::move(info), std::move(grid), box);
}

void checkMagic(const std::string& path) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), std::fclose);
    if (!f) throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
    unsigned char m[4] = {};
    // OpenVDB's magic number 0x56444220 ("VDB "), stored little-endian.
    if (std::fread(m, 1, 4, f.get()) != 4 || m[0] != 0x20 || m[1] != 0x42 || m[2] != 0x44 || m[3] != 0x56)
        throw InputError(path, "header", "not an OpenVDB file (no VDB magic number)");
}

// io::File reads a truncated file without complaint (its stream just stops
// delivering bytes), so the grids are read through io::Stream from a stream
// that throws on a short read. That reads every grid of the file, not only
// the chosen one; VDB trees are sparse, and files hold few grids. It also
// keeps the grids in file order, which "the first scalar grid" refers to.
openvdb::GridPtrVecPtr readAllGrids(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "", "cannot open");
    in.exceptions(std::ios::failbit | std::ios::badbit);
    openvdb::io::Stream stream(in, /*delayLoad=*/false);
    return stream.getGrids();
}

}  // namespace

std::unique_ptr<SlabSource> openVdb(const std::string& path, const ImportOptions& opts) {
    initOpenVdb();
    checkMagic(path);
    // OpenVDB allocates the lengths its header declares before reading them.
    format::checkVdbHeader(path, /*stream=*/true);
    try {
        openvdb::GridPtrVecPtr grids = readAllGrids(path);
        openvdb::GridBase::Ptr grid = chooseGrid(path, *grids, opts.grid);
        if (auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(grid)) return gridSource<openvdb::FloatGrid>(path, opts, f);
        if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(grid)) return gridSource<openvdb::DoubleGrid>(path, opts, d);
        throw InputError(path, "grid", "grid '" + grid->getName() + "' is not a scalar float or double grid");
    } catch (const InputError&) {
        throw;
    } catch (const std::ios_base::failure&) {
        throw InputError(path, "header", "truncated or unreadable OpenVDB file (it ends too early)");
    } catch (const std::bad_alloc&) {
        throw InputError(path, "header", "unreadable OpenVDB file (its sizes are implausible)");
    } catch (const std::exception& e) {
        throw InputError(path, "header", std::string("unreadable OpenVDB file: ") + e.what());
    }
}

}  // namespace svi::sparse
