// Importers on small generated fixtures of every format (every voxel
// checked), and on the shared real data sets (geometry plus sanity checks).
#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>

#include "../test_util.h"
#include "import_fixtures.h"
#include "shared_oracle.h"
#include "sparse/errors.h"
#include "sparse/importers.h"

namespace {

using namespace svi::sparse;
using svi::test::encode;
using svi::test::ScratchDir;
using svi::test::testPattern;
using svi::test::writeFile;
using svi::test::writeGzip;

double decode(ValueType t, const std::byte* p) {
    auto load = [p](auto v) {
        std::memcpy(&v, p, sizeof v);
        return double(v);
    };
    switch (t) {
    case ValueType::U8: return load(uint8_t());
    case ValueType::I8: return load(int8_t());
    case ValueType::U16: return load(uint16_t());
    case ValueType::I16: return load(int16_t());
    case ValueType::U32: return load(uint32_t());
    case ValueType::I32: return load(int32_t());
    case ValueType::F32: return load(float());
    case ValueType::F64: return load(double());
    }
    return 0;
}

// Reads 1 slice, then 3, then the rest, as a converter with uneven slabs would.
std::vector<double> readAll(SlabSource& s) {
    const VolumeInfo& info = s.info();
    const size_t elementBytes = bytesOf(info.type);
    const uint64_t sliceElements = info.dims[0] * info.dims[1];
    std::vector<double> values;
    const uint64_t steps[] = {1, 3};
    for (int i = 0; s.remainingSlices() > 0; ++i) {
        uint64_t n = i < 2 ? std::min(steps[i], s.remainingSlices()) : s.remainingSlices();
        std::vector<std::byte> buf(n * sliceElements * elementBytes);
        s.readSlices(n, buf);
        for (size_t k = 0; k < buf.size(); k += elementBytes) values.push_back(decode(info.type, &buf[k]));
    }
    return values;
}

template <typename T>
std::vector<double> asDoubles(const std::vector<T>& v) {
    return std::vector<double>(v.begin(), v.end());
}

::testing::AssertionResult sameValues(const std::vector<double>& got, const std::vector<double>& want) {
    if (got.size() != want.size())
        return ::testing::AssertionFailure() << got.size() << " values, expected " << want.size();
    for (size_t i = 0; i < got.size(); ++i)
        if (got[i] != want[i])
            return ::testing::AssertionFailure() << "value " << i << " is " << got[i] << ", expected " << want[i];
    return ::testing::AssertionSuccess();
}

void expectGeometry(const VolumeInfo& info, Dims dims, ValueType type, Vec3d spacing, Vec3d origin = {0, 0, 0}) {
    EXPECT_EQ(info.dims, dims);
    EXPECT_EQ(info.type, type) << nameOf(info.type);
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(info.spacing[a], spacing[a], 1e-6) << "axis " << a;
        EXPECT_NEAR(info.origin[a], origin[a], 1e-6) << "axis " << a;
    }
}

// ---- raw --------------------------------------------------------------------

TEST(ImportRaw, BothByteOrdersWithHeaderBytes) {
    ScratchDir dir;
    auto values = testPattern<int16_t>(5, 4, 6, -3, 100);
    for (bool big : {false, true}) {
        std::string path = dir.file(big ? "v_be.raw" : "v_le.raw");
        writeFile(path, "HEADER!!" + encode(values, big));
        ImportOptions o;
        o.dims = Dims{5, 4, 6};
        o.type = ValueType::I16;
        o.bigEndian = big;
        o.headerBytes = 8;
        o.spacing = Vec3d{0.5, 1, 2};
        auto s = openVolume(path, o);
        expectGeometry(s->info(), {5, 4, 6}, ValueType::I16, {0.5, 1, 2});
        EXPECT_EQ(s->info().sourceFormat, "raw");
        EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values))) << (big ? "big" : "little");
    }
}

template <typename T>
void checkRawType(ValueType t, double scale, double offset) {
    ScratchDir dir;
    auto values = testPattern<T>(3, 7, 5, scale, offset);
    std::string path = dir.file("v.bin");
    writeFile(path, encode(values, true));
    ImportOptions o;
    o.dims = Dims{3, 7, 5};
    o.type = t;
    o.bigEndian = true;
    auto s = openVolume(path, o);
    expectGeometry(s->info(), {3, 7, 5}, t, {1, 1, 1});
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values))) << nameOf(t);
}

TEST(ImportRaw, EveryValueType) {
    checkRawType<uint8_t>(ValueType::U8, 2, 3);
    checkRawType<int8_t>(ValueType::I8, 1, -48);
    checkRawType<uint16_t>(ValueType::U16, 600, 7);
    checkRawType<int16_t>(ValueType::I16, -300, 11);
    checkRawType<uint32_t>(ValueType::U32, 40000000, 1);
    checkRawType<int32_t>(ValueType::I32, -20000000, 5);
    checkRawType<float>(ValueType::F32, 0.25, -10);
    checkRawType<double>(ValueType::F64, 1e-3, 1e6);
}

// ---- NRRD -------------------------------------------------------------------

TEST(ImportNrrd, AttachedRawBigEndian) {
    ScratchDir dir;
    auto values = testPattern<uint16_t>(6, 5, 7, 500, 3);
    std::string path = dir.file("a.nrrd");
    writeFile(path,
              "NRRD0004\n# a comment\ntype: unsigned short\ndimension: 3\nsizes: 6 5 7\n"
              "endian: big\nencoding: raw\nspacings: 0.5 0.25 2\nspace origin: (1,-2, 3.5)\n"
              "content:=ignored\n\n" +
                  encode(values, true));
    auto s = openVolume(path);
    expectGeometry(s->info(), {6, 5, 7}, ValueType::U16, {0.5, 0.25, 2}, {1, -2, 3.5});
    EXPECT_EQ(s->info().sourceFormat, "nrrd");
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, AttachedGzipWithSpaceDirections) {
    ScratchDir dir;
    auto values = testPattern<float>(4, 6, 9, 0.5, -7);
    std::string data = dir.file("payload.gz");
    writeGzip(data, encode(values));
    std::string header =
        "NRRD0005\ntype: float\ndimension: 3\nsizes: 4 6 9\nendian: little\nencoding: gzip\n"
        "space: right-anterior-superior\nspace directions: (0,2,0) (3,0,4) (0, 0, 1.5)\n"
        "space origin: (10,20,30)\n\n";
    std::string path = dir.file("g.nrrd");
    writeFile(path, header + svi::test::readFile(data));
    auto s = openVolume(path);
    expectGeometry(s->info(), {4, 6, 9}, ValueType::F32, {2, 5, 1.5}, {10, 20, 30});
    // Already RAS: the directions as given, unit length (axis 1 is sheared, not rotated).
    const std::array<Vec3d, 3> axes{{{0, 1, 0}, {0.6, 0, 0.8}, {0, 0, 1}}};
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) EXPECT_NEAR(s->info().axes[a][r], axes[a][r], 1e-12) << a << "," << r;
    EXPECT_EQ(s->info().worldFrame, "RAS");
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, DetachedRawWithLineAndByteSkip) {
    ScratchDir dir;
    auto values = testPattern<int32_t>(5, 3, 4, -100000, 17);
    writeFile(dir.file("data.bin"), "first line\nsecond\nXYZW" + encode(values));
    std::string path = dir.file("d.nhdr");
    writeFile(path,
              "NRRD0004\ntype: int32\ndimension: 3\nsizes: 5 3 4\nendian: little\nencoding: raw\n"
              "line skip: 2\nbyte skip: 4\ndata file: data.bin\n");
    auto s = openVolume(path);
    expectGeometry(s->info(), {5, 3, 4}, ValueType::I32, {1, 1, 1});
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, DetachedByteSkipMinusOneReadsFromTheEnd) {
    ScratchDir dir;
    auto values = testPattern<int8_t>(7, 2, 3, 1, -40);
    writeFile(dir.file("data.raw"), std::string(37, 'x') + encode(values));
    std::string path = dir.file("d.nhdr");
    writeFile(path,
              "NRRD0004\ntype: signed char\ndimension: 3\nsizes: 7 2 3\nencoding: raw\n"
              "byte skip: -1\ndata file: ./data.raw\n");
    auto s = openVolume(path);
    EXPECT_EQ(s->info().type, ValueType::I8);
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, DetachedGzip) {
    ScratchDir dir;
    auto values = testPattern<double>(3, 4, 11, 1.5, -1);
    writeGzip(dir.file("data.raw.gz"), encode(values, true));
    std::string path = dir.file("d.nhdr");
    writeFile(path,
              "NRRD0004\ntype: double\ndimension: 3\nsizes: 3 4 11\nendian: big\nencoding: gz\n"
              "spacings: 1 2 3\ndata file: data.raw.gz\n");
    auto s = openVolume(path);
    expectGeometry(s->info(), {3, 4, 11}, ValueType::F64, {1, 2, 3});
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, GzipByteSkipAppliesToInflatedData) {
    ScratchDir dir;
    auto values = testPattern<uint8_t>(4, 4, 4);
    writeGzip(dir.file("data.gz"), "0123456789" + encode(values));
    std::string path = dir.file("d.nhdr");
    writeFile(path,
              "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\nbyte skip: 10\n"
              "data file: data.gz\n");
    auto s = openVolume(path);
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, ConcatenatedGzipMembersAreOneStream) {
    ScratchDir dir;
    auto values = testPattern<uint8_t>(4, 4, 4);
    const std::string data = encode(values);
    ScratchDir tmp;
    writeGzip(tmp.file("a.gz"), data.substr(0, 20));
    writeGzip(tmp.file("b.gz"), data.substr(20));
    writeFile(dir.file("ab.gz"), svi::test::readFile(tmp.file("a.gz")) + svi::test::readFile(tmp.file("b.gz")));
    std::string path = dir.file("d.nhdr");
    writeFile(path, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\ndata file: ab.gz\n");
    auto s = openVolume(path);
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, MultiFilePattern) {
    ScratchDir dir;
    const uint64_t nx = 5, ny = 3, nz = 6;
    auto values = testPattern<int16_t>(nx, ny, nz, -50, 9);
    for (uint64_t z = 0; z < nz; ++z) {
        std::vector<int16_t> slice(values.begin() + long(z * nx * ny), values.begin() + long((z + 1) * nx * ny));
        char name[32];
        std::snprintf(name, sizeof name, "slice%03d.raw", int(2 * z + 10));
        writeFile(dir.file(name), encode(slice));
    }
    std::string path = dir.file("m.nhdr");
    writeFile(path,
              "NRRD0004\ntype: short\ndimension: 3\nsizes: 5 3 6\nendian: little\nencoding: raw\n"
              "spacings: 3.2 3.2 1.5\ndata file: slice%03d.raw 10 20 2\n");
    auto s = openVolume(path);
    expectGeometry(s->info(), {nx, ny, nz}, ValueType::I16, {3.2, 3.2, 1.5});
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, MultiFilePatternDescending) {
    ScratchDir dir;
    auto values = testPattern<uint8_t>(2, 2, 3);
    for (int z = 0; z < 3; ++z)
        writeFile(dir.file("s" + std::to_string(3 - z)), encode(std::vector<uint8_t>(
                                                            values.begin() + 4 * z, values.begin() + 4 * z + 4)));
    std::string path = dir.file("m.nhdr");
    writeFile(path, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 3\nencoding: raw\ndata file: s%d 3 1 -1\n");
    auto s = openVolume(path);
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, PatternWithSubdimHoldsTheWholeVolume) {
    ScratchDir dir;
    auto values = testPattern<uint8_t>(4, 4, 6);
    writeFile(dir.file("part1.raw"), encode(values));
    std::string path = dir.file("m.nhdr");
    writeFile(path,
              "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 6\nencoding: raw\n"
              "data file: part%d.raw 1 1 1 3\n");
    auto s = openVolume(path);
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, ListOfGzipFiles) {
    ScratchDir dir;
    const uint64_t nx = 3, ny = 4, nz = 5;
    auto values = testPattern<uint16_t>(nx, ny, nz, 700, 1);
    std::string list;
    for (uint64_t z = 0; z < nz; ++z) {
        std::vector<uint16_t> slice(values.begin() + long(z * nx * ny), values.begin() + long((z + 1) * nx * ny));
        std::string name = "z" + std::to_string(z) + ".gz";
        writeGzip(dir.file(name), encode(slice, true));
        list += name + "\n";
    }
    std::string path = dir.file("l.nhdr");
    writeFile(path,
              "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 3 4 5\nendian: big\nencoding: gzip\n"
              "data file: LIST\n" + list);
    auto s = openVolume(path);
    expectGeometry(s->info(), {nx, ny, nz}, ValueType::U16, {1, 1, 1});
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNrrd, EveryTypeSpelling) {
    const std::vector<std::pair<std::string, ValueType>> spellings = {
        {"uchar", ValueType::U8},          {"unsigned char", ValueType::U8},
        {"uint8", ValueType::U8},          {"uint8_t", ValueType::U8},
        {"signed char", ValueType::I8},    {"int8", ValueType::I8},
        {"int8_t", ValueType::I8},         {"short", ValueType::I16},
        {"short int", ValueType::I16},     {"signed short", ValueType::I16},
        {"signed short int", ValueType::I16}, {"int16", ValueType::I16},
        {"int16_t", ValueType::I16},       {"ushort", ValueType::U16},
        {"unsigned short", ValueType::U16}, {"unsigned short int", ValueType::U16},
        {"uint16", ValueType::U16},        {"uint16_t", ValueType::U16},
        {"int", ValueType::I32},           {"signed int", ValueType::I32},
        {"int32", ValueType::I32},         {"int32_t", ValueType::I32},
        {"uint", ValueType::U32},          {"unsigned int", ValueType::U32},
        {"uint32", ValueType::U32},        {"uint32_t", ValueType::U32},
        {"float", ValueType::F32},         {"double", ValueType::F64},
    };
    ScratchDir dir;
    for (const auto& [spelling, type] : spellings) {
        std::string path = dir.file("t.nrrd");
        writeFile(path, "NRRD0004\ntype: " + spelling +
                            "\ndimension: 3\nsizes: 1 1 2\nendian: little\nencoding: raw\n\n" +
                            std::string(2 * bytesOf(type), '\0'));
        auto s = openVolume(path);
        EXPECT_EQ(s->info().type, type) << spelling;
        EXPECT_EQ(readAll(*s), std::vector<double>(2, 0.0)) << spelling;
    }
}

TEST(ImportNrrd, Dimension4WithASizeOneAxis) {
    ScratchDir dir;
    auto values = testPattern<uint8_t>(4, 3, 2);
    for (std::string sizes : {"1 4 3 2", "4 3 2 1"}) {
        std::string spacings = sizes[0] == '1' ? "nan 2 3 4" : "2 3 4 nan";
        std::string path = dir.file("d4.nrrd");
        writeFile(path, "NRRD0004\ntype: uchar\ndimension: 4\nsizes: " + sizes + "\nspacings: " + spacings +
                            "\nencoding: raw\n\n" + encode(values));
        auto s = openVolume(path);
        expectGeometry(s->info(), {4, 3, 2}, ValueType::U8, {2, 3, 4});
        EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values))) << sizes;
    }
}

TEST(ImportNrrd, SpacingOptionOverridesTheHeader) {
    ScratchDir dir;
    std::string path = dir.file("o.nrrd");
    writeFile(path, "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nspacings: 1 1 1\nencoding: raw\n\n" +
                        std::string(8, '\1'));
    ImportOptions o;
    o.spacing = Vec3d{0.1, 0.2, 0.3};
    o.dims = Dims{9, 9, 9};  // ignored for a headered format
    auto s = openVolume(path, o);
    expectGeometry(s->info(), {2, 2, 2}, ValueType::U8, {0.1, 0.2, 0.3});
}

// ---- MetaImage --------------------------------------------------------------

TEST(ImportMetaImage, DetachedRawBigEndianWithHeaderSize) {
    ScratchDir dir;
    auto values = testPattern<int16_t>(4, 5, 6, -400, 3);
    writeFile(dir.file("vol.raw"), std::string(16, '#') + encode(values, true));
    std::string path = dir.file("vol.mhd");
    writeFile(path,
              "ObjectType = Image\nNDims = 3\nDimSize = 4 5 6\nElementType = MET_SHORT\n"
              "ElementSpacing = 0.5 0.75 2.5\nOffset = -1 2 -3\nBinaryData = True\n"
              "BinaryDataByteOrderMSB = True\nHeaderSize = 16\nElementDataFile = vol.raw\n");
    auto s = openVolume(path);
    // MetaImage's world is LPS; svi's RAS: x and y change sign.
    expectGeometry(s->info(), {4, 5, 6}, ValueType::I16, {0.5, 0.75, 2.5}, {1, -2, -3});
    EXPECT_EQ(s->info().sourceFormat, "metaimage");
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportMetaImage, DetachedCompressedWithSize) {
    ScratchDir dir;
    auto values = testPattern<double>(5, 2, 7, -0.125, 4);
    std::string z = svi::test::zlibCompress(encode(values));
    writeFile(dir.file("vol.zraw"), z);
    std::string path = dir.file("vol.mhd");
    writeFile(path,
              "NDims = 3\nDimSize = 5 2 7\nElementType = MET_DOUBLE\nElementSize = 2 2 2\n"
              "CompressedData = True\nCompressedDataSize = " + std::to_string(z.size()) +
                  "\nElementDataFile = vol.zraw\n");
    auto s = openVolume(path);
    expectGeometry(s->info(), {5, 2, 7}, ValueType::F64, {2, 2, 2});
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportMetaImage, LocalRawAndCompressed) {
    ScratchDir dir;
    auto values = testPattern<uint32_t>(3, 3, 5, 1e7, 2);
    const std::string header =
        "ObjectType = Image\nNDims = 3\nDimSize = 3 3 5\nElementType = MET_UINT\n"
        "ElementByteOrderMSB = False\nPosition = 5 6 7\nElementNumberOfChannels = 1\n";
    std::string plain = dir.file("plain.mha");
    writeFile(plain, header + "ElementDataFile = LOCAL\n" + encode(values));
    std::string packed = dir.file("packed.mha");
    writeFile(packed, header + "CompressedData = True\nElementDataFile = LOCAL\n" +
                          svi::test::zlibCompress(encode(values)));
    for (const auto& path : {plain, packed}) {
        auto s = openVolume(path);
        expectGeometry(s->info(), {3, 3, 5}, ValueType::U32, {1, 1, 1}, {-5, -6, 7});  // LPS -> RAS
        EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values))) << path;
    }
}

TEST(ImportMetaImage, SlicePatternAndList) {
    ScratchDir dir;
    auto values = testPattern<uint8_t>(4, 2, 3, 2, 1);
    std::string list;
    for (int z = 0; z < 3; ++z) {
        std::vector<uint8_t> slice(values.begin() + 8 * z, values.begin() + 8 * z + 8);
        writeFile(dir.file("img" + std::to_string(z + 1) + ".raw"), encode(slice));
        list += "img" + std::to_string(z + 1) + ".raw\n";
    }
    const std::string header = "NDims = 3\nDimSize = 4 2 3\nElementType = MET_UCHAR\n";
    writeFile(dir.file("p.mhd"), header + "ElementDataFile = img%d.raw 1 3 1\n");
    writeFile(dir.file("l.mhd"), header + "ElementDataFile = LIST 2D\n" + list);
    for (auto name : {"p.mhd", "l.mhd"}) {
        auto s = openVolume(dir.file(name));
        EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values))) << name;
    }
}

// ---- NIfTI ------------------------------------------------------------------

std::string niftiFile(svi::test::NiftiHeader h, const std::string& data) {
    return svi::test::niftiHeaderBytes(h) + data;
}

TEST(ImportNifti, PlainBothByteOrders) {
    ScratchDir dir;
    auto values = testPattern<int16_t>(6, 4, 5, -200, 5);
    for (bool big : {false, true}) {
        svi::test::NiftiHeader h;
        h.dim = {3, 6, 4, 5, 1, 1, 1, 1};
        h.datatype = 4;
        h.bitpix = 16;
        h.pixdim = {1, 0.9f, 1.1f, 3, 0, 0, 0, 0};
        h.qoffset = {-90, 126, -72};
        h.bigEndian = big;
        std::string path = dir.file(big ? "be.nii" : "le.nii");
        writeFile(path, niftiFile(h, encode(values, big)));
        auto s = openVolume(path);
        expectGeometry(s->info(), {6, 4, 5}, ValueType::I16, {0.9, 1.1, 3}, {-90, 126, -72});
        EXPECT_EQ(s->info().sourceFormat, "nifti");
        EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values))) << path;
    }
}

TEST(ImportNifti, GzipWithExtensionGap) {
    ScratchDir dir;
    auto values = testPattern<float>(5, 5, 4, 0.5, -3);
    svi::test::NiftiHeader h;
    h.dim = {4, 5, 5, 4, 1, 1, 1, 1};  // a single time point
    h.datatype = 16;
    h.bitpix = 32;
    h.voxOffset = 400;
    std::string path = dir.file("f.nii.gz");
    writeGzip(path, niftiFile(h, encode(values)));
    auto s = openVolume(path);
    expectGeometry(s->info(), {5, 5, 4}, ValueType::F32, {1, 1, 1});
    EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
}

TEST(ImportNifti, EveryDatatype) {
    ScratchDir dir;
    auto check = [&](auto sample, int16_t code, ValueType type) {
        using T = decltype(sample);
        auto values = testPattern<T>(3, 2, 4, 3, std::is_signed_v<T> ? -20 : 0);
        svi::test::NiftiHeader h;
        h.dim = {3, 3, 2, 4, 1, 1, 1, 1};
        h.datatype = code;
        h.bitpix = int16_t(8 * sizeof(T));
        std::string path = dir.file("t.nii");
        writeFile(path, niftiFile(h, encode(values)));
        auto s = openVolume(path);
        EXPECT_EQ(s->info().type, type) << code;
        EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values))) << code;
    };
    check(uint8_t(), 2, ValueType::U8);
    check(int16_t(), 4, ValueType::I16);
    check(int32_t(), 8, ValueType::I32);
    check(float(), 16, ValueType::F32);
    check(double(), 64, ValueType::F64);
    check(int8_t(), 256, ValueType::I8);
    check(uint16_t(), 512, ValueType::U16);
    check(uint32_t(), 768, ValueType::U32);
}

TEST(ImportNifti, ScalingYieldsFloat) {
    ScratchDir dir;
    auto values = testPattern<int16_t>(4, 3, 5, -10, 7);
    std::vector<double> scaled;
    for (auto v : values) scaled.push_back(double(float(v * 2.5 - 10)));
    svi::test::NiftiHeader h;
    h.dim = {3, 4, 3, 5, 1, 1, 1, 1};
    h.datatype = 4;
    h.bitpix = 16;
    h.sclSlope = 2.5f;
    h.sclInter = -10;
    for (bool gz : {false, true}) {
        std::string path = dir.file(gz ? "s.nii.gz" : "s.nii");
        if (gz)
            writeGzip(path, niftiFile(h, encode(values)));
        else
            writeFile(path, niftiFile(h, encode(values)));
        auto s = openVolume(path);
        EXPECT_EQ(s->info().type, ValueType::F32);
        EXPECT_TRUE(sameValues(readAll(*s), scaled)) << path;
    }
}

TEST(ImportNifti, IdentityScalingKeepsTheType) {
    ScratchDir dir;
    auto values = testPattern<uint8_t>(2, 3, 4);
    for (float slope : {0.f, 1.f}) {
        svi::test::NiftiHeader h;
        h.dim = {3, 2, 3, 4, 1, 1, 1, 1};
        h.sclSlope = slope;
        h.sclInter = 0;
        std::string path = dir.file("i.nii");
        writeFile(path, niftiFile(h, encode(values)));
        auto s = openVolume(path);
        EXPECT_EQ(s->info().type, ValueType::U8) << slope;
        EXPECT_TRUE(sameValues(readAll(*s), asDoubles(values)));
    }
}

// ---- OpenVDB ----------------------------------------------------------------

void writeVdb(const std::string& path, openvdb::GridPtrVec grids) {
    openvdb::initialize();
    openvdb::io::File(path).write(grids);
}

TEST(ImportVdb, FogGridWithInactiveVoxels) {
    ScratchDir dir;
    auto grid = openvdb::FloatGrid::create(-1.f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto xf = openvdb::math::Transform::createLinearTransform(0.5);
    xf->postTranslate(openvdb::Vec3d(1, 2, 3));
    grid->setTransform(xf);
    const openvdb::Coord lo(-3, 4, 10), hi(6, 9, 14);  // bbox of the active voxels
    auto acc = grid->getAccessor();
    std::vector<double> expected;
    for (int z = lo.z(); z <= hi.z(); ++z)
        for (int y = lo.y(); y <= hi.y(); ++y)
            for (int x = lo.x(); x <= hi.x(); ++x) {
                bool active = (x + y + z) % 3 != 0 || x == lo.x() || x == hi.x() || y == lo.y() ||
                              y == hi.y() || z == lo.z() || z == hi.z();
                float v = float(x * 0.25 + y * 2 + z * 0.125);
                if (active) acc.setValue(openvdb::Coord(x, y, z), v);
                expected.push_back(active ? v : -1.0);
            }
    std::string path = dir.file("fog.vdb");
    writeVdb(path, {grid});

    auto s = openVolume(path);
    const auto o = xf->indexToWorld(lo);
    expectGeometry(s->info(), {10, 6, 5}, ValueType::F32, {0.5, 0.5, 0.5}, {o.x(), o.y(), o.z()});
    EXPECT_EQ(s->info().sourceFormat, "vdb");
    EXPECT_TRUE(sameValues(readAll(*s), expected));
}

TEST(ImportVdb, DoubleGridAndGridSelection) {
    ScratchDir dir;
    auto vel = openvdb::Vec3SGrid::create();
    vel->setName("vel");
    vel->tree().setValue(openvdb::Coord(0, 0, 0), openvdb::Vec3s(1, 2, 3));
    auto temp = openvdb::DoubleGrid::create(0.0);
    temp->setName("temperature");
    std::vector<double> expected;
    for (int z = 0; z < 3; ++z)
        for (int y = 0; y < 2; ++y)
            for (int x = 0; x < 2; ++x) {
                temp->tree().setValue(openvdb::Coord(x, y, z), 1e-3 * (x + 10 * y + 100 * z) + 1e9);
                expected.push_back(1e-3 * (x + 10 * y + 100 * z) + 1e9);
            }
    auto other = openvdb::FloatGrid::create();
    other->setName("other");
    other->tree().setValue(openvdb::Coord(5, 5, 5), 2.f);
    std::string path = dir.file("multi.vdb");
    writeVdb(path, {vel, temp, other});

    auto s = openVolume(path);  // the first scalar grid, skipping the vector one
    expectGeometry(s->info(), {2, 2, 3}, ValueType::F64, {1, 1, 1});
    EXPECT_TRUE(sameValues(readAll(*s), expected));

    ImportOptions o;
    o.grid = "other";
    auto s2 = openVolume(path, o);
    expectGeometry(s2->info(), {1, 1, 1}, ValueType::F32, {1, 1, 1}, {5, 5, 5});
    EXPECT_EQ(readAll(*s2), std::vector<double>{2.0});
}

TEST(ImportVdb, LevelSetBecomesDensity) {
    ScratchDir dir;
    const float radius = 6, voxel = 0.5f, halfWidth = 3;
    auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
        radius, openvdb::Vec3f(1, 0, 0), voxel, halfWidth);
    sphere->setName("sphere");
    std::string path = dir.file("sphere.vdb");
    writeVdb(path, {sphere});

    auto s = openVolume(path);
    const VolumeInfo info = s->info();
    EXPECT_EQ(info.type, ValueType::F32);
    EXPECT_NEAR(info.spacing[0], voxel, 1e-9);
    // The density covers the interior: about 2 * radius / voxel voxels across.
    for (int a = 0; a < 3; ++a) {
        EXPECT_GE(info.dims[a], uint64_t(2 * radius / voxel) - 2) << a;
        EXPECT_LE(info.dims[a], uint64_t(2 * (radius / voxel + halfWidth)) + 1) << a;
    }
    auto values = readAll(*s);
    auto at = [&](uint64_t x, uint64_t y, uint64_t z) {
        return values[(z * info.dims[1] + y) * info.dims[0] + x];
    };
    EXPECT_EQ(at(info.dims[0] / 2, info.dims[1] / 2, info.dims[2] / 2), 1.0);  // interior
    EXPECT_EQ(at(0, 0, 0), 0.0);  // a bbox corner lies outside the sphere
    EXPECT_TRUE(std::all_of(values.begin(), values.end(), [](double v) { return v >= 0 && v <= 1; }));
    EXPECT_TRUE(std::any_of(values.begin(), values.end(), [](double v) { return v > 0 && v < 1; }))
        << "no ramp across the narrow band";
    // The centre of the sphere sits at world (1, 0, 0).
    for (int a = 0; a < 3; ++a) {
        double centre = info.origin[a] + info.spacing[a] * double(info.dims[a] - 1) / 2;
        EXPECT_NEAR(centre, a == 0 ? 1.0 : 0.0, voxel) << a;
    }
}

// ---- format detection -------------------------------------------------------

TEST(ImportDetect, ByContentWhateverTheName) {
    ScratchDir dir;
    auto values = testPattern<uint8_t>(2, 2, 2);
    writeFile(dir.file("nrrd.dat"),
              "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\n" + encode(values));
    writeFile(dir.file("meta.txt"), "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n"
                                    "ElementDataFile = LOCAL\n" + encode(values));
    svi::test::NiftiHeader h;
    h.dim = {3, 2, 2, 2, 1, 1, 1, 1};
    writeFile(dir.file("nifti.img"), niftiFile(h, encode(values)));
    h.bigEndian = true;
    writeGzip(dir.file("nifti.gz"), niftiFile(h, encode(values)));
    auto grid = openvdb::FloatGrid::create();
    grid->tree().setValue(openvdb::Coord(0, 0, 0), 1.f);
    writeVdb(dir.file("grid.bin"), {grid});

    const std::vector<std::pair<std::string, std::string>> cases = {
        {"nrrd.dat", "nrrd"}, {"meta.txt", "metaimage"}, {"nifti.img", "nifti"},
        {"nifti.gz", "nifti"}, {"grid.bin", "vdb"}};
    for (const auto& [name, format] : cases) {
        auto s = openVolume(dir.file(name));
        EXPECT_EQ(s->info().sourceFormat, format) << name;
        readAll(*s);
    }
}

TEST(ImportDetect, ForcedFormatAndUnknownFormat) {
    ScratchDir dir;
    std::string path = dir.file("volume.nrrd");
    writeFile(path, std::string(27, '\7'));
    ImportOptions o;
    o.format = "raw";
    o.dims = Dims{3, 3, 3};
    o.type = ValueType::U8;
    auto s = openVolume(path, o);
    EXPECT_EQ(readAll(*s), std::vector<double>(27, 7.0));

    std::string unknown = dir.file("volume.xyz");
    writeFile(unknown, "just some text\n");
    try {
        openVolume(unknown);
        FAIL() << "no error for an unknown format";
    } catch (const svi::InputError& e) {
        EXPECT_NE(std::string(e.what()).find(knownFormats()), std::string::npos) << e.what();
    }
    o.format = "tiff";
    EXPECT_THROW(openVolume(path, o), svi::InputError);
}

// ---- shared real data sets ----------------------------------------------------

struct Range {
    double min = INFINITY, max = -INFINITY;
};

Range rangeOf(const std::vector<double>& v) {
    Range r;
    for (double x : v) {
        r.min = std::min(r.min, x);
        r.max = std::max(r.max, x);
    }
    return r;
}

std::unique_ptr<SlabSource> openShared(const std::string& relative, const ImportOptions& o = {}) {
    std::string path = svi::test::sharedData(relative);
    if (path.empty()) return nullptr;
    return openVolume(path, o);
}

#define OPEN_SHARED_OR_SKIP(var, relative, ...)                                                  \
    auto var = openShared(relative __VA_OPT__(, ) __VA_ARGS__);                                            \
    if (!var) GTEST_SKIP() << "shared data set " << relative << " is absent (../shared/data)";

/// The importer's voxels equal an independent decode of the file's bytes
/// (shared_oracle.h), value for value.
void expectEqualsIndependentDecode(SlabSource& s, const std::string& relative) {
    auto want = svi::test::decodeShared(relative);
    ASSERT_TRUE(want);
    ASSERT_EQ(s.info().dims, want->dims);
    ASSERT_EQ(s.info().type, want->type);
    std::vector<double> w;
    const size_t vb = bytesOf(want->type);
    for (size_t k = 0; k < want->bytes.size(); k += vb) w.push_back(decode(want->type, &want->bytes[k]));
    EXPECT_TRUE(sameValues(readAll(s), w));
}

TEST(ImportShared, HeadSqNrrdMultiFileInt16) {
    OPEN_SHARED_OR_SKIP(s, "vtk_headsq/quarter.nhdr");
    expectGeometry(s->info(), {64, 64, 93}, ValueType::I16, {3.2, 3.2, 1.5});
    expectEqualsIndependentDecode(*s, "vtk_headsq/quarter.nhdr");
}

TEST(ImportShared, Lidc2NrrdDetachedGzipUint8) {
    OPEN_SHARED_OR_SKIP(s, "vtkjs_lidc2/LIDC2.nhdr");
    expectGeometry(s->info(), {256, 256, 133}, ValueType::U8, {1.40625, 1.40625, 2.5});
    expectEqualsIndependentDecode(*s, "vtkjs_lidc2/LIDC2.nhdr");
}

TEST(ImportShared, HeadMrMetaImage) {
    OPEN_SHARED_OR_SKIP(s, "vtk_headmr/HeadMRVolume.mhd");
    expectGeometry(s->info(), {48, 62, 42}, ValueType::U8, {4, 4, 4});
    expectEqualsIndependentDecode(*s, "vtk_headmr/HeadMRVolume.mhd");
}

TEST(ImportShared, EngineNiftiGzip) {
    OPEN_SHARED_OR_SKIP(s, "opensci/engine.nii.gz");
    // From the header's bytes: pixdim 1, 1, 1; the sform's translation
    // (srow_x/y/z[3]) -127, -127, -64, with an identity rotation.
    expectGeometry(s->info(), {256, 256, 128}, ValueType::U8, {1, 1, 1}, {-127, -127, -64});
    expectEqualsIndependentDecode(*s, "opensci/engine.nii.gz");
}

TEST(ImportShared, FuelNiftiGzip) {
    OPEN_SHARED_OR_SKIP(s, "opensci/fuel.nii.gz");
    expectGeometry(s->info(), {64, 33, 32}, ValueType::U8, {1, 1, 1}, {-31, -16, -16});  // as engine's
    expectEqualsIndependentDecode(*s, "opensci/fuel.nii.gz");
}

TEST(ImportShared, Colin27NiftiGzip) {
    OPEN_SHARED_OR_SKIP(s, "colin27/ch2.nii.gz");
    // 1 mm (README); the sform (code 4, MNI) translation -90, -125, -71.
    expectGeometry(s->info(), {181, 217, 181}, ValueType::U8, {1, 1, 1}, {-90, -125, -71});
    expectEqualsIndependentDecode(*s, "colin27/ch2.nii.gz");
}

TEST(ImportShared, BuckyRawMatchesADirectRead) {
    ImportOptions o;
    o.dims = Dims{32, 32, 32};
    o.type = ValueType::U8;
    OPEN_SHARED_OR_SKIP(s, "cuda_bucky/Bucky_32x32x32_uint8.raw", o);
    expectGeometry(s->info(), {32, 32, 32}, ValueType::U8, {1, 1, 1});
    expectEqualsIndependentDecode(*s, "cuda_bucky/Bucky_32x32x32_uint8.raw");
}

TEST(ImportShared, SmokeVdbDensity) {
    ImportOptions o;
    o.grid = "density";
    OPEN_SHARED_OR_SKIP(s, "openvdb_samples/smoke.vdb", o);
    // ../shared/data/openvdb_samples/smoke.vdb.vdb_print.txt (3 significant
    // digits): active bbox [1, 2, 1] -> [111, 223, 112], voxel 0.476,
    // translation (-34, -13.1, -26.4), max value 5.71484, 1,049,275 active voxels.
    const VolumeInfo& info = s->info();
    EXPECT_EQ(info.dims, (Dims{111, 222, 112}));
    EXPECT_EQ(info.type, ValueType::F32);
    const Vec3d minIndex{1, 2, 1}, translation{-34, -13.1, -26.4};
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(info.spacing[a], 0.476, 5e-4) << a;
        EXPECT_NEAR(info.origin[a], translation[a] + minIndex[a] * info.spacing[a], 0.05) << a;
    }
    auto values = readAll(*s);
    Range r = rangeOf(values);
    EXPECT_EQ(r.min, 0.0);  // background
    EXPECT_NEAR(r.max, 5.71484, 1e-3);
    // Active voxels may hold 0 too, so at most that many are non-zero.
    uint64_t nonzero = uint64_t(std::count_if(values.begin(), values.end(), [](double v) { return v != 0; }));
    EXPECT_GT(nonzero, 1000000u);
    EXPECT_LE(nonzero, 1049275u);
    s.reset();
    OPEN_SHARED_OR_SKIP(again, "openvdb_samples/smoke.vdb", o);
    expectEqualsIndependentDecode(*again, "openvdb_samples/smoke.vdb");
}

}  // namespace
