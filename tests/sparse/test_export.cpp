// svi export: a level or region of a store as one OpenVDB float grid, raw
// voxels or NRRD. The grid is read back with OpenVDB itself and the NRRD with
// svi's importer, and both are checked against the voxels the store was
// written from, with a rotated, anisotropic, offset geometry so that a wrong
// transform shows.
#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <algorithm>
#include <random>

#include "sparse/errors.h"
#include "sparse/export.h"
#include "sparse/importers.h"
#include "sparse/store.h"
#include "../test_util.h"

namespace svi {
namespace {

using namespace sparse;
namespace fs = std::filesystem;

constexpr Dims kDims{37, 30, 26};

/// u16 blobs (background 0) with a geometry whose index axes are permuted,
/// flipped and anisotropic, at a non-zero origin.
struct Fixture {
    test::ScratchDir dir;
    std::vector<uint16_t> voxels = std::vector<uint16_t>(voxelCount(kDims), 0);
    std::unique_ptr<Store> store;

    Fixture() {
        std::mt19937 rng(5);
        for (int b = 0; b < 5; ++b) {
            const double cx = rng() % kDims[0], cy = rng() % kDims[1], cz = rng() % kDims[2], r = 4 + rng() % 5;
            for (uint64_t z = 0; z < kDims[2]; ++z)
                for (uint64_t y = 0; y < kDims[1]; ++y)
                    for (uint64_t x = 0; x < kDims[0]; ++x)
                        if (std::hypot(x - cx, y - cy, z - cz) < r) voxels[(z * kDims[1] + y) * kDims[0] + x] = 100 + rng() % 900;
        }
        VolumeInfo vi;
        vi.dims = kDims;
        vi.type = ValueType::U16;
        vi.spacing = {0.5, 1.25, 2.0};
        vi.origin = {-10, 3, 7};
        vi.axes = {{{0, 1, 0}, {-1, 0, 0}, {0, 0, 1}}};
        vi.worldFrame = "RAS";
        vi.sourcePath = "blobs";
        std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(voxels.data()), voxels.size() * 2);
        auto src = memorySource(vi, bytes);
        WriteOptions wo;
        wo.brickSize = 8;
        writeStore(*src, dir.file("s.vdb"), wo);
        store = Store::open(dir.file("s.vdb"));
    }
    uint16_t at(uint64_t x, uint64_t y, uint64_t z) const { return voxels[(z * kDims[1] + y) * kDims[0] + x]; }
};

TEST(Export, VdbGridHoldsTheVoxelsWhereTheStorePutsThem) {
    Fixture f;
    ExportOptions o;
    o.region = wholeLevel(f.store->info(), 0);
    const auto s = exportStore(*f.store, f.dir.file("d.vdb"), ExportFormat::Vdb, o);
    openvdb::initialize();
    openvdb::io::File file(f.dir.file("d.vdb"));
    file.open();
    auto grids = file.getGrids();
    ASSERT_EQ(grids->size(), 1u);
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
    ASSERT_TRUE(grid) << "one float grid";
    EXPECT_EQ(grid->getName(), "density");
    uint64_t nonBackground = 0;
    auto acc = grid->getConstAccessor();
    for (uint64_t z = 0; z < kDims[2]; ++z)
        for (uint64_t y = 0; y < kDims[1]; ++y)
            for (uint64_t x = 0; x < kDims[0]; ++x) {
                const openvdb::Coord c{int(x), int(y), int(z)};
                ASSERT_EQ(acc.getValue(c), float(f.at(x, y, z))) << x << "," << y << "," << z;
                EXPECT_EQ(acc.isValueOn(c), f.at(x, y, z) != 0);
                nonBackground += f.at(x, y, z) != 0;
            }
    EXPECT_EQ(grid->activeVoxelCount(), nonBackground) << "only the voxels inside the volume that are not background";
    EXPECT_EQ(s.activeVoxels, nonBackground);
    // World position of voxel (i,j,k) from the documented geometry.
    for (const openvdb::Vec3d ijk : {openvdb::Vec3d(0, 0, 0), openvdb::Vec3d(36, 2, 25), openvdb::Vec3d(5, 29, 11)}) {
        const openvdb::Vec3d w = grid->indexToWorld(ijk);
        const openvdb::Vec3d expect(-10 - 1.25 * ijk[1], 3 + 0.5 * ijk[0], 7 + 2.0 * ijk[2]);
        EXPECT_NEAR((w - expect).length(), 0, 1e-9) << ijk;
    }
}

TEST(Export, NormalizedLevelOneRegion) {
    Fixture f;
    ExportOptions o;
    o.region = parseRegion(f.store->info(), 1, "3,2,1,12,9,7", "--region");
    o.normalize = true;
    exportStore(*f.store, f.dir.file("d.vdb"), ExportFormat::Vdb, o);
    std::vector<std::byte> level1(voxelCount(o.region.size) * 2);
    readRegion(*f.store, o.region, level1);
    openvdb::initialize();
    openvdb::io::File file(f.dir.file("d.vdb"));
    file.open();
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("density"));
    ASSERT_TRUE(grid);
    const auto& range = f.store->info().valueRange;
    const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
    EXPECT_TRUE(openvdb::CoordBBox(openvdb::Coord(3, 2, 1), openvdb::Coord(14, 10, 7)).isInside(box)) << box;
    auto acc = grid->getConstAccessor();
    for (uint64_t z = 0; z < 7; ++z)
        for (uint64_t y = 0; y < 9; ++y)
            for (uint64_t x = 0; x < 12; ++x) {
                uint16_t v;
                std::memcpy(&v, level1.data() + ((z * 9 + y) * 12 + x) * 2, 2);
                EXPECT_NEAR(acc.getValue(openvdb::Coord(int(3 + x), int(2 + y), int(1 + z))),
                            (v - range[0]) / (range[1] - range[0]), 1e-6);
            }
    // A level-1 voxel covers 2^3 level-0 voxels; its centre is offset half a level-0 voxel.
    const openvdb::Vec3d w = grid->indexToWorld(openvdb::Vec3d(0, 0, 0));
    EXPECT_NEAR((w - openvdb::Vec3d(-10 - 1.25 * 0.5, 3 + 0.5 * 0.5, 7 + 2.0 * 0.5)).length(), 0, 1e-9);
}

TEST(Export, NrrdReadsBackWithItsGeometry) {
    Fixture f;
    ExportOptions o;
    o.region = parseRegion(f.store->info(), 0, "4,5,6,20,17,13", "--region");
    exportStore(*f.store, f.dir.file("r.nrrd"), ExportFormat::Nrrd, o);
    auto back = openVolume(f.dir.file("r.nrrd"));
    const auto& vi = back->info();
    EXPECT_EQ(vi.dims, (Dims{20, 17, 13}));
    EXPECT_EQ(vi.type, ValueType::U16);
    EXPECT_EQ(vi.worldFrame, "RAS");
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(vi.spacing[a], f.store->info().spacing[a], 1e-12);
        for (int r = 0; r < 3; ++r) EXPECT_NEAR(vi.axes[a][r], f.store->info().axes[a][r], 1e-12);
    }
    const Vec3d o0 = f.store->voxelToWorld(0, {4, 5, 6});
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(vi.origin[r], o0[r], 1e-9);
    std::vector<uint16_t> got(voxelCount(vi.dims));
    back->readSlices(vi.dims[2], std::span(reinterpret_cast<std::byte*>(got.data()), got.size() * 2));
    for (uint64_t z = 0; z < 13; ++z)
        for (uint64_t y = 0; y < 17; ++y)
            for (uint64_t x = 0; x < 20; ++x)
                ASSERT_EQ(got[(z * 17 + y) * 20 + x], f.at(4 + x, 5 + y, 6 + z)) << x << "," << y << "," << z;
}

TEST(Export, RawIsTheRegionsVoxels) {
    Fixture f;
    ExportOptions o;
    o.region = wholeLevel(f.store->info(), 0);
    exportStore(*f.store, f.dir.file("r.raw"), ExportFormat::Raw, o);
    EXPECT_EQ(test::readFile(f.dir.file("r.raw")),
              std::string(reinterpret_cast<const char*>(f.voxels.data()), f.voxels.size() * 2));
}

TEST(ExportCli, BadInputIsRefusedWithoutOutput) {
    Fixture f;
    const std::string s = f.dir.file("s.vdb");
    struct Case {
        std::vector<std::string> args;
        std::string names;
    };
    const std::vector<Case> cases{
        {{"export", s, f.dir.file("o.tiff")}, "format"},
        {{"export", s, f.dir.file("o.vdb"), "--format", "obj"}, "format"},
        {{"export", s, f.dir.file("o.vdb"), "--level", "9"}, "--level"},
        {{"export", s, f.dir.file("o.vdb"), "--region", "0,0,0,38,1,1"}, "--region"},
        {{"export", s, f.dir.file("o.vdb"), "--region", "0,0,0,0,1,1"}, "--region"},
        {{"export", s, f.dir.file("o.vdb"), "--region", "1,2,3"}, "--region"},
        {{"export", s, f.dir.file("o.vdb"), "--memory", "4K"}, "--memory"},
        {{"export", f.dir.file("missing.vdb"), f.dir.file("o.vdb")}, "missing.vdb"},
        {{"export", s, f.dir.file("o.vdb"), "--tf", "no-such-tf.json"}, "no-such-tf.json"},
        {{"export", s, f.dir.file("o.vdb"), "--tf", "grayscale", "--normalize"}, "--tf"},
    };
    for (const auto& c : cases) {
        const auto r = test::runSvi(c.args);
        EXPECT_EQ(r.exitCode, 2) << r.output;
        EXPECT_NE(r.output.find(c.names), std::string::npos) << r.output;
        EXPECT_FALSE(fs::exists(f.dir.file("o.vdb")));
        EXPECT_FALSE(fs::exists(f.dir.file("o.tiff")));
    }
    for (const auto& e : fs::directory_iterator(f.dir.path()))
        EXPECT_EQ(e.path().filename().string().find(".partial-"), std::string::npos) << e.path();
    const auto ok = test::runSvi({"export", s, f.dir.file("o.raw"), "--level", "1"});
    EXPECT_EQ(ok.exitCode, 0) << ok.output;
    EXPECT_NE(ok.output.find("--dims 19,15,13 --type u16"), std::string::npos) << ok.output;
}

// --tf writes the medium svi renders: sigma_t = -ln(1 - alpha(v)) / delta_ref
// per world unit (delta_ref 0.5, the smallest spacing), written out here
// from a two-point ramp (alpha 0 at 300, 0.6 at 900): values at or below 300
// are invisible and stay inactive, like the background.
TEST(ExportCli, ExtinctionUnderATransferFunction) {
    Fixture f;
    const std::string tf = f.dir.file("ramp.json");
    test::writeFile(tf, R"({"svi_transfer_function": 1, "points": [
        {"value": 300, "rgba": [1, 1, 1, 0]}, {"value": 900, "rgba": [1, 1, 1, 0.6]}]})");
    const auto r = test::runSvi({"export", f.dir.file("s.vdb"), f.dir.file("e.vdb"), "--tf", tf});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    openvdb::initialize();
    openvdb::io::File file(f.dir.file("e.vdb"));
    file.open();
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("density"));
    ASSERT_TRUE(grid);
    EXPECT_NE(grid->metaValue<std::string>("svi:values").find("extinction"), std::string::npos);
    auto acc = grid->getConstAccessor();
    uint64_t visible = 0;
    for (uint64_t z = 0; z < kDims[2]; ++z)
        for (uint64_t y = 0; y < kDims[1]; ++y)
            for (uint64_t x = 0; x < kDims[0]; ++x) {
                const double v = f.at(x, y, z), alpha = std::clamp((v - 300) / 600, 0.0, 1.0) * 0.6;
                const double sigma = -std::log(1 - alpha) / 0.5;
                const openvdb::Coord c{int(x), int(y), int(z)};
                ASSERT_NEAR(acc.getValue(c), sigma, 1e-5 * (1 + sigma)) << x << "," << y << "," << z << ": " << v;
                EXPECT_EQ(acc.isValueOn(c), alpha > 0) << x << "," << y << "," << z;
                visible += alpha > 0;
            }
    EXPECT_GT(visible, 100u);
    EXPECT_EQ(grid->activeVoxelCount(), visible);
}

}  // namespace
}  // namespace svi
