// Orientation, end to end on the host side: each importer's index-to-world
// map against the world positions its format's own rules give (computed here
// from the raw header numbers, independently of the importers' code), and
// the store keeping that map in its metadata and its grids' transforms.
#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "../test_util.h"
#include "import_fixtures.h"
#include "sparse/errors.h"
#include "sparse/importers.h"
#include "sparse/store.h"

namespace {

using namespace svi::sparse;
using svi::test::NiftiHeader;
using svi::test::niftiHeaderBytes;
using svi::test::ScratchDir;
using svi::test::writeFile;

// World positions are compared to 1e-5 of their size: the headers hold
// float32 numbers, read the same way here and in the importer, and the rest
// is double arithmetic.
constexpr double kWorldTolerance = 1e-5;

// The importer's placement, by the convention VolumeInfo documents.
Vec3d placed(const VolumeInfo& info, const Vec3d& idx) {
    Vec3d w = info.origin;
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) w[r] += info.axes[a][r] * info.spacing[a] * idx[a];
    return w;
}

void expectNear(const Vec3d& got, const Vec3d& want, const std::string& what) {
    for (int r = 0; r < 3; ++r)
        EXPECT_NEAR(got[r], want[r], kWorldTolerance * (1 + std::abs(want[r]))) << what << ", coordinate " << r;
}

const std::vector<Vec3d> kProbeVoxels = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {3, 4, 2}, {5, 1, 3}};

std::string niftiFile(const ScratchDir& d, const std::string& name, const NiftiHeader& h) {
    const std::string path = d.file(name);
    writeFile(path, niftiHeaderBytes(h) + std::string(size_t(h.dim[1]) * size_t(h.dim[2]) * size_t(h.dim[3]), '\x07'));
    return path;
}

NiftiHeader niftiBase() {
    NiftiHeader h;
    h.dim = {3, 6, 5, 4, 1, 1, 1, 1};
    h.pixdim = {1, 1, 1, 1, 0, 0, 0, 0};
    return h;
}

// Method 2 of nifti1.h, written out: R from (b, c, d), a = sqrt(1 - b^2 - c^2 - d^2),
// x = R [pixdim1 i, pixdim2 j, qfac pixdim3 k] + qoffset.
Vec3d qformWorld(const NiftiHeader& h, const Vec3d& ijk) {
    const double b = h.quatern[0], c = h.quatern[1], d = h.quatern[2];
    const double a = std::sqrt(std::max(0.0, 1.0 - (b * b + c * c + d * d)));
    const double R[3][3] = {{a * a + b * b - c * c - d * d, 2 * b * c - 2 * a * d, 2 * b * d + 2 * a * c},
                            {2 * b * c + 2 * a * d, a * a + c * c - b * b - d * d, 2 * c * d - 2 * a * b},
                            {2 * b * d - 2 * a * c, 2 * c * d + 2 * a * b, a * a + d * d - c * c - b * b}};
    const double qfac = h.pixdim[0] < 0 ? -1 : 1;
    const double v[3] = {h.pixdim[1] * ijk[0], h.pixdim[2] * ijk[1], qfac * h.pixdim[3] * ijk[2]};
    Vec3d w{};
    for (int r = 0; r < 3; ++r) w[r] = R[r][0] * v[0] + R[r][1] * v[1] + R[r][2] * v[2] + h.qoffset[r];
    return w;
}

// Method 3: x = srow_x . (i, j, k, 1), and so on.
Vec3d sformWorld(const NiftiHeader& h, const Vec3d& ijk) {
    Vec3d w{};
    for (int r = 0; r < 3; ++r)
        w[r] = double(h.srow[r][0]) * ijk[0] + double(h.srow[r][1]) * ijk[1] + double(h.srow[r][2]) * ijk[2] + h.srow[r][3];
    return w;
}

TEST(Orientation, NiftiPermutedFlippedSform) {
    ScratchDir d;
    NiftiHeader h = niftiBase();
    h.sformCode = 2;  // aligned to another scan
    // Index i runs towards -x (2 mm), j towards +z (1.5 mm), k towards +y (3 mm).
    h.srow = {{{-2, 0, 0, 30}, {0, 0, 3, -20}, {0, 1.5f, 0, 5}}};
    // A qform that disagrees: the sform must win.
    h.qformCode = 1;
    h.quatern = {0, 0, 1};
    h.qoffset = {7, 7, 7};
    auto s = openVolume(niftiFile(d, "sform.nii", h));
    const VolumeInfo& info = s->info();
    EXPECT_EQ(info.worldFrame, "RAS");
    EXPECT_NEAR(info.spacing[0], 2, 1e-12);
    EXPECT_NEAR(info.spacing[1], 1.5, 1e-12);
    EXPECT_NEAR(info.spacing[2], 3, 1e-12);
    for (const auto& v : kProbeVoxels) expectNear(placed(info, v), sformWorld(h, v), "sform voxel");
    // Spelled out for one voxel: (3, 4, 2) -> (30 - 6, -20 + 6, 5 + 6).
    expectNear(placed(info, {3, 4, 2}), {24, -14, 11}, "sform voxel (3,4,2)");
}

TEST(Orientation, NiftiQformWithNegativeQfac) {
    ScratchDir d;
    NiftiHeader h = niftiBase();
    h.qformCode = 1;
    h.sformCode = 0;
    h.pixdim = {-1, 2, 3, 4, 0, 0, 0, 0};           // qfac = -1: k runs against R's third column
    h.quatern = {0, 0, float(std::sqrt(0.5))};      // 90 degrees about z
    h.qoffset = {10, 20, 30};
    auto s = openVolume(niftiFile(d, "qform.nii", h));
    const VolumeInfo& info = s->info();
    EXPECT_EQ(info.worldFrame, "RAS");
    for (const auto& v : kProbeVoxels) expectNear(placed(info, v), qformWorld(h, v), "qform voxel");
    // R = rotation of 90 degrees about z: (2i, 3j, -4k) -> (-3j, 2i, -4k).
    expectNear(placed(info, {3, 4, 2}), {10 - 12, 20 + 6, 30 - 8}, "qform voxel (3,4,2)");

    // An oblique rotation, (b, c, d) of no special angle.
    h.quatern = {0.1f, -0.2f, 0.3f};
    auto o = openVolume(niftiFile(d, "oblique.nii", h));
    for (const auto& v : kProbeVoxels) expectNear(placed(o->info(), v), qformWorld(h, v), "oblique qform voxel");
}

TEST(Orientation, NiftiWithoutQformOrSformIsPixdimOnly) {
    ScratchDir d;
    NiftiHeader h = niftiBase();
    h.qformCode = 0;
    h.pixdim = {1, 2, 3, 4, 0, 0, 0, 0};
    h.qoffset = {10, 20, 30};  // ignored by method 1
    auto s = openVolume(niftiFile(d, "method1.nii", h));
    expectNear(placed(s->info(), {3, 4, 2}), {6, 12, 8}, "method 1 voxel");
    EXPECT_EQ(s->info().worldFrame, "as stored");
}

TEST(Orientation, NrrdLpsSpaceDirectionsBecomeRas) {
    ScratchDir d;
    // In LPS: i steps 2 along -P (anterior), j 1.5 along +L, k 3 along +S,
    // with a small rotation in the k direction.
    const double dirs[3][3] = {{0, -2, 0}, {1.5, 0, 0}, {0, 0.6, 2.9}};
    const double origin[3] = {100, 50, -20};
    writeFile(d.file("lps.nrrd"),
              "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 6 5 4\nencoding: raw\n"
              "space: left-posterior-superior\nspace directions: (0,-2,0) (1.5,0,0) (0,0.6,2.9)\n"
              "space origin: (100,50,-20)\n\n" +
                  std::string(6 * 5 * 4, '\x01'));
    auto s = openVolume(d.file("lps.nrrd"));
    EXPECT_EQ(s->info().worldFrame, "RAS");
    for (const auto& v : kProbeVoxels) {
        double lps[3];
        for (int r = 0; r < 3; ++r) lps[r] = origin[r] + dirs[0][r] * v[0] + dirs[1][r] * v[1] + dirs[2][r] * v[2];
        expectNear(placed(s->info(), v), {-lps[0], -lps[1], lps[2]}, "NRRD voxel");
    }
    EXPECT_NEAR(s->info().spacing[2], std::sqrt(0.36 + 2.9 * 2.9), 1e-12);
}

TEST(Orientation, SameScanFromNiftiAndNrrdLandsInTheSamePlace) {
    ScratchDir d;
    NiftiHeader h = niftiBase();
    h.sformCode = 1;
    h.srow = {{{-2, 0, 0, 30}, {0, 0, 3, -20}, {0, 1.5f, 0, 5}}};
    auto n = openVolume(niftiFile(d, "scan.nii", h));
    // The same map written in LPS, as an LPS tool would: x and y negated.
    writeFile(d.file("scan.nrrd"),
              "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 6 5 4\nencoding: raw\n"
              "space: LPS\nspace directions: (2,0,0) (0,0,1.5) (0,-3,0)\nspace origin: (-30,20,5)\n\n" +
                  std::string(6 * 5 * 4, '\x01'));
    auto r = openVolume(d.file("scan.nrrd"));
    for (const auto& v : kProbeVoxels) expectNear(placed(r->info(), v), placed(n->info(), v), "NRRD against NIfTI");
}

TEST(Orientation, MetaImageTransformMatrixIsLps) {
    ScratchDir d;
    // ITK's order: the first three numbers are index axis 0's direction.
    const double m[9] = {0, 1, 0, -1, 0, 0, 0, 0, 1};
    const double spacing[3] = {2, 3, 4}, offset[3] = {5, 6, 7};
    writeFile(d.file("t.mhd"), "ObjectType = Image\nNDims = 3\nDimSize = 6 5 4\nElementType = MET_UCHAR\n"
                               "ElementSpacing = 2 3 4\nOffset = 5 6 7\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\n"
                               "AnatomicalOrientation = RAI\nElementDataFile = t.raw\n");
    writeFile(d.file("t.raw"), std::string(6 * 5 * 4, '\x02'));
    auto s = openVolume(d.file("t.mhd"));
    EXPECT_EQ(s->info().worldFrame, "RAS");
    for (const auto& v : kProbeVoxels) {
        double lps[3];
        for (int r = 0; r < 3; ++r)
            lps[r] = offset[r] + m[r] * spacing[0] * v[0] + m[3 + r] * spacing[1] * v[1] + m[6 + r] * spacing[2] * v[2];
        expectNear(placed(s->info(), v), {-lps[0], -lps[1], lps[2]}, "MetaImage voxel");
    }
}

TEST(Orientation, MetaImageCompressedDataSizeSmallerThanItsStream) {
    ScratchDir d;
    std::string voxels;
    for (int i = 0; i < 64; ++i) voxels += char(i * 3);
    const std::string z = svi::test::zlibCompress(voxels);
    const std::string head = "ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\nCompressedData = True\n";
    // The declared size stops short of the stream; the stream itself ends
    // cleanly with the 64 bytes the dims need: read, with a warning.
    writeFile(d.file("short.mha"), head + "CompressedDataSize = " + std::to_string(z.size() - 6) +
                                       "\nElementDataFile = LOCAL\n" + z);
    auto s = openVolume(d.file("short.mha"));
    std::vector<std::byte> buf(64);
    s->readSlices(4, buf);
    for (int i = 0; i < 64; ++i) EXPECT_EQ(uint8_t(buf[size_t(i)]), uint8_t(i * 3)) << "voxel " << i;
    const auto r = svi::test::runSvi({"convert", d.file("short.mha"), d.file("short.vdb")});
    EXPECT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(r.output.find("warning"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("CompressedDataSize"), std::string::npos) << r.output;

    // Short too, but the stream holds more than the dims need: refused.
    const std::string big = svi::test::zlibCompress(voxels + voxels);
    writeFile(d.file("long.mha"), head + "CompressedDataSize = " + std::to_string(big.size() - 6) +
                                      "\nElementDataFile = LOCAL\n" + big);
    auto l = openVolume(d.file("long.mha"));
    EXPECT_THROW(l->readSlices(4, buf), svi::InputError);  // the excess shows at the stream's end
    auto rr = svi::test::runSvi({"convert", d.file("long.mha"), d.file("long.vdb")});
    EXPECT_EQ(rr.exitCode, 2) << rr.output;
    EXPECT_FALSE(std::filesystem::exists(d.file("long.vdb")));
}

TEST(Orientation, VdbGridWithARotatedAffine) {
    ScratchDir d;
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    grid->setName("density");
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    m.preScale(openvdb::Vec3d(0.5, 0.75, 1.25));
    m.postRotate(openvdb::math::Z_AXIS, 0.5);
    m.postTranslate(openvdb::Vec3d(3, -4, 5));
    grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
    const openvdb::Coord lo(-2, 1, 3);
    for (int z = 0; z < 4; ++z)
        for (int y = 0; y < 5; ++y)
            for (int x = 0; x < 6; ++x) grid->tree().setValue(lo + openvdb::Coord(x, y, z), 1.f + x);
    openvdb::io::File(d.file("r.vdb")).write({grid});
    auto s = openVolume(d.file("r.vdb"));
    EXPECT_EQ(s->info().dims, (Dims{6, 5, 4}));
    for (const auto& v : kProbeVoxels) {
        const openvdb::Vec3d w = grid->indexToWorld(openvdb::Vec3d(lo.x() + v[0], lo.y() + v[1], lo.z() + v[2]));
        expectNear(placed(s->info(), v), {w.x(), w.y(), w.z()}, "VDB voxel");
    }
}

TEST(Orientation, VersionOneStoreReadsAsIdentityAxes) {
    ScratchDir d;
    NiftiHeader h = niftiBase();
    h.qformCode = 0;
    h.sformCode = 1;
    h.srow = {{{0, 1, 0, 0}, {-1, 0, 0, 0}, {0, 0, 1, 0}}};
    auto src = openVolume(niftiFile(d, "r.nii", h));
    writeStore(*src, d.file("r.vdb"));
    // Version 1 predates the axes: the same file with its version set to 1
    // in place (an int32 metadata value: name, type name, byte count, value)
    // must read with identity axes, whatever else the file holds.
    std::string bytes = svi::test::readFile(d.file("r.vdb"));
    const std::string key = std::string("svi:format_version") + std::string("\x05\0\0\0int32\x04\0\0\0", 13);
    const size_t at = bytes.find(key);
    ASSERT_NE(at, std::string::npos);
    ASSERT_EQ(bytes[at + key.size()], '\x02');
    bytes[at + key.size()] = '\x01';
    writeFile(d.file("v1.vdb"), bytes);
    auto v2 = Store::open(d.file("r.vdb"));
    auto v1 = Store::open(d.file("v1.vdb"));
    EXPECT_NEAR(v2->info().axes[0][1], -1, 1e-12);
    EXPECT_EQ(v1->info().axes, (std::array<Vec3d, 3>{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}));
    EXPECT_EQ(v1->info().worldFrame, "as stored");
}

TEST(Orientation, StoreKeepsTheAffineInMetadataAndGridTransforms) {
    ScratchDir d;
    NiftiHeader h = niftiBase();
    h.dim = {3, 20, 12, 10, 1, 1, 1, 1};  // 8^3 bricks: three levels, so level 1 has a grid
    h.qformCode = 0;
    h.sformCode = 1;
    h.srow = {{{-2, 0, 0, 30}, {0, 0, 3, -20}, {0, 1.5f, 0, 5}}};
    const std::string nii = niftiFile(d, "s.nii", h);
    auto src = openVolume(nii);
    WriteOptions wo;
    wo.brickSize = 8;
    writeStore(*src, d.file("s.vdb"), wo);
    auto store = Store::open(d.file("s.vdb"));
    const StoreInfo& si = store->info();
    EXPECT_EQ(si.worldFrame, "RAS");
    for (const auto& v : kProbeVoxels) expectNear(store->voxelToWorld(0, v), sformWorld(h, v), "Store::voxelToWorld");
    // Level 1 voxel (1, 1, 0) is centred on level-0 voxels 2..3, 2..3, 0..1.
    expectNear(store->voxelToWorld(1, {1, 1, 0}), sformWorld(h, {2.5, 2.5, 0.5}), "level 1");

    // What any OpenVDB reader sees: the chunk grids' transforms.
    openvdb::initialize();
    openvdb::io::File f(d.file("s.vdb"));
    f.open();
    auto l0 = f.readGrid("L0.0.0.0");
    for (const auto& v : kProbeVoxels) {
        const openvdb::Vec3d w = l0->indexToWorld(openvdb::Vec3d(v[0], v[1], v[2]));
        expectNear({w.x(), w.y(), w.z()}, sformWorld(h, v), "L0 grid transform");
    }
    auto l1 = f.readGrid("L1.0.0.0");
    const openvdb::Vec3d w1 = l1->indexToWorld(openvdb::Vec3d(1, 1, 0));
    expectNear({w1.x(), w1.y(), w1.z()}, sformWorld(h, {2.5, 2.5, 0.5}), "L1 grid transform");
    f.close();

    // svi info prints the affine; svi compare sees differing axes.
    auto info = svi::test::runSvi({"info", d.file("s.vdb")});
    EXPECT_EQ(info.exitCode, 0) << info.output;
    EXPECT_NE(info.output.find("axes"), std::string::npos) << info.output;
    EXPECT_NE(info.output.find("RAS"), std::string::npos) << info.output;
    auto json = svi::test::runSvi({"info", "--json", d.file("s.vdb")});
    EXPECT_NE(json.output.find("\"index_to_world\""), std::string::npos) << json.output;

    NiftiHeader g = h;
    g.srow = {{{2, 0, 0, 30}, {0, 0, 3, -20}, {0, 1.5f, 0, 5}}};  // i not flipped
    auto src2 = openVolume(niftiFile(d, "t.nii", g));
    writeStore(*src2, d.file("t.vdb"), wo);
    auto other = Store::open(d.file("t.vdb"));
    auto diff = firstDifference(*store, *other);
    ASSERT_TRUE(diff.has_value());
    EXPECT_NE(diff->find("axes"), std::string::npos) << *diff;
    auto cmp = svi::test::runSvi({"compare", d.file("s.vdb"), d.file("t.vdb")});
    EXPECT_EQ(cmp.exitCode, 1) << cmp.output;
    EXPECT_NE(cmp.output.find("axes"), std::string::npos) << cmp.output;
}

TEST(Orientation, MalformedAffineExitsWithCode2AndNoStore) {
    ScratchDir d;
    NiftiHeader h = niftiBase();
    h.sformCode = 1;
    h.srow = {{{1, 2, 0, 0}, {0, 0, 0, 0}, {0, 0, 1, 0}}};  // i and j parallel
    const std::string nii = niftiFile(d, "bad.nii", h);
    auto r = svi::test::runSvi({"convert", nii, d.file("bad.vdb")});
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_NE(r.output.find("bad.nii"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("srow_x"), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(d.file("bad.vdb")));
}

}  // namespace
