// DICOM series: the real three-slice MR series of ../shared/data, and CT
// series written with GDCM's own writer (rescaled, oblique, files named out
// of slice order), read back through svi's importer; series that do not
// form one regular volume refused naming the tag.
#include <gdcmAttribute.h>
#include <gdcmImageReader.h>
#include <gdcmImageWriter.h>
#include <gdcmReader.h>
#include <gdcmWriter.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "sparse/errors.h"
#include "sparse/importers.h"
#include "../test_util.h"

namespace svi {
namespace {

using namespace sparse;
namespace fs = std::filesystem;

std::vector<std::byte> readAll(SlabSource& src) {
    const auto& vi = src.info();
    std::vector<std::byte> out(voxelCount(vi.dims) * bytesOf(vi.type));
    src.readSlices(vi.dims[2], out);
    return out;
}

TEST(Dicom, RealSeriesSortsByPositionAndLandsInRas) {
    const std::string dir = test::sharedData("tcia_dicom_stack");
    if (dir.empty()) GTEST_SKIP() << "../shared/data/tcia_dicom_stack is absent";
    auto src = openVolume(dir);
    const auto& vi = src->info();
    EXPECT_EQ(vi.sourceFormat, "dicom");
    EXPECT_EQ(vi.dims, (Dims{512, 512, 3}));
    EXPECT_EQ(vi.type, ValueType::U16);
    EXPECT_EQ(vi.worldFrame, "RAS");
    EXPECT_NEAR(vi.spacing[0], 0.9765625, 1e-9);
    EXPECT_NEAR(vi.spacing[2], 12, 1e-9);
    // The README: 1-3.dcm at z = -12 is the first slice. LPS (-250, -250, -12) is RAS (250, 250, -12).
    EXPECT_NEAR(vi.origin[0], 250, 1e-6);
    EXPECT_NEAR(vi.origin[1], 250, 1e-6);
    EXPECT_NEAR(vi.origin[2], -12, 1e-6);
    EXPECT_EQ(vi.axes[0], (Vec3d{-1, 0, 0}));
    EXPECT_EQ(vi.axes[1], (Vec3d{0, -1, 0}));
    EXPECT_EQ(vi.axes[2], (Vec3d{0, 0, 1}));
    const auto voxels = readAll(*src);
    for (auto [file, z] : {std::pair{"1-3.dcm", 0}, std::pair{"1-2.dcm", 1}, std::pair{"1-1.dcm", 2}}) {
        gdcm::ImageReader r;
        r.SetFileName((fs::path(dir) / file).c_str());
        ASSERT_TRUE(r.Read());
        std::vector<char> buf(r.GetImage().GetBufferLength());
        r.GetImage().GetBuffer(buf.data());
        ASSERT_EQ(buf.size(), size_t(512) * 512 * 2);
        EXPECT_EQ(std::memcmp(buf.data(), voxels.data() + size_t(z) * buf.size(), buf.size()), 0) << file << " is slice " << z;
    }
}

struct CtSlice {
    double position;  // along the normal, mm
    std::string series = "1.2.826.0.1.3680043.2.1125.1";
    double slope = 1, intercept = -1024;
    std::string sopClass = "1.2.840.10008.5.1.4.1.1.2";  // CT Image Storage
};

constexpr uint32_t kW = 16, kH = 12;
uint16_t stored(uint32_t x, uint32_t y, uint32_t z) { return uint16_t((x * 37 + y * 101 + z * 509) % 4096); }

/// An oblique CT slice (rows rotated 30 degrees about z, then tilted),
/// 12 bits stored in 16, written by GDCM.
void writeCt(const std::string& path, uint32_t z, const CtSlice& s, const double cosines[6], const double normal[3]) {
    gdcm::ImageWriter w;
    gdcm::Image& im = w.GetImage();
    im.SetNumberOfDimensions(2);
    im.SetDimension(0, kW);
    im.SetDimension(1, kH);
    gdcm::PixelFormat pf(gdcm::PixelFormat::UINT16);
    pf.SetBitsStored(12);
    pf.SetHighBit(11);
    im.SetPixelFormat(pf);
    im.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
    im.SetDirectionCosines(cosines);
    im.SetSpacing(0, 0.7);
    im.SetSpacing(1, 0.8);
    for (int a = 0; a < 3; ++a) im.SetOrigin(a, 10.0 * (a + 1) + s.position * normal[a]);
    im.SetIntercept(s.intercept);
    im.SetSlope(s.slope);
    std::vector<uint16_t> px(kW * kH);
    for (uint32_t y = 0; y < kH; ++y)
        for (uint32_t x = 0; x < kW; ++x) px[y * kW + x] = stored(x, y, z);
    gdcm::DataElement pixels(gdcm::Tag(0x7fe0, 0x0010));
    pixels.SetByteValue(reinterpret_cast<const char*>(px.data()), uint32_t(px.size() * 2));
    im.SetDataElement(pixels);
    gdcm::DataSet& ds = w.GetFile().GetDataSet();
    gdcm::Attribute<0x0008, 0x0016> sop;
    sop.SetValue(s.sopClass);
    ds.Replace(sop.GetAsDataElement());
    gdcm::Attribute<0x0020, 0x000e> series;
    series.SetValue(s.series);
    ds.Replace(series.GetAsDataElement());
    w.SetFileName(path.c_str());
    ASSERT_TRUE(w.Write()) << path;
}

struct Oblique {
    double cosines[6], normal[3];
    Oblique() {
        const double c = std::cos(0.5236), s = std::sin(0.5236), t = std::cos(0.3), u = std::sin(0.3);
        const double row[3] = {c, s, 0}, col[3] = {-s * t, c * t, u};
        for (int i = 0; i < 3; ++i) cosines[i] = row[i], cosines[3 + i] = col[i];
        normal[0] = row[1] * col[2] - row[2] * col[1];
        normal[1] = row[2] * col[0] - row[0] * col[2];
        normal[2] = row[0] * col[1] - row[1] * col[0];
    }
};

/// Writes slices at the given positions into `dir`, named so that a name
/// sort would put them out of order.
void writeSeries(const std::string& dir, const std::vector<CtSlice>& slices) {
    fs::create_directories(dir);
    const Oblique o;
    for (uint32_t i = 0; i < slices.size(); ++i)
        writeCt(dir + "/IM" + std::to_string((7 * i + 3) % 10) + "_" + std::to_string(i) + ".dcm", i, slices[i], o.cosines,
                o.normal);
}

TEST(Dicom, RescaledObliqueCtSeries) {
    test::ScratchDir dir;
    // Written in slice order 0..4 at positions that are not sorted.
    writeSeries(dir.file("ct"), {{5.0}, {-2.5}, {2.5}, {0.0}, {7.5}});
    auto src = openVolume(dir.file("ct"));
    const auto& vi = src->info();
    ASSERT_EQ(vi.dims, (Dims{kW, kH, 5}));
    EXPECT_EQ(vi.type, ValueType::I16) << "slope 1, intercept -1024 over 12 bits fits int16";
    EXPECT_NEAR(vi.spacing[0], 0.7, 1e-9);
    EXPECT_NEAR(vi.spacing[1], 0.8, 1e-9);
    EXPECT_NEAR(vi.spacing[2], 2.5, 1e-9);
    const Oblique o;
    for (int a = 0; a < 3; ++a) {
        const double* lps = a == 0 ? o.cosines : a == 1 ? o.cosines + 3 : o.normal;
        EXPECT_NEAR(vi.axes[a][0], -lps[0], 1e-6) << "axis " << a;
        EXPECT_NEAR(vi.axes[a][1], -lps[1], 1e-6) << "axis " << a;
        EXPECT_NEAR(vi.axes[a][2], lps[2], 1e-6) << "axis " << a;
        // The first slice is the one at -2.5 along the normal (written second).
        const double first = 10.0 * (a + 1) - 2.5 * o.normal[a];
        EXPECT_NEAR(vi.origin[a], a < 2 ? -first : first, 1e-4);
    }
    const auto voxels = readAll(*src);
    const uint32_t order[5] = {1, 3, 2, 0, 4};  // written index of each sorted slice
    for (uint32_t z = 0; z < 5; ++z)
        for (uint32_t y = 0; y < kH; ++y)
            for (uint32_t x = 0; x < kW; ++x) {
                int16_t v;
                std::memcpy(&v, voxels.data() + ((size_t(z) * kH + y) * kW + x) * 2, 2);
                ASSERT_EQ(v, int(stored(x, y, order[z])) - 1024) << x << "," << y << "," << z;
            }
}

// A multi-frame (enhanced) file made of a series by GDCM's own gdcmtar
// (libgdcm-tools, installed by tools/setup.sh): `gdcmtar --enhance` puts
// the slices into one file's frames, each with its position in the
// Per-frame Functional Groups. The file reads as the series it was made
// of: the same geometry, the same voxels. Returns the file, alone in a folder.
std::string enhance(test::ScratchDir& dir, const std::string& series, const std::string& name) {
    const std::string out = dir.file(name + "-tar");
    const std::string log = dir.file(name + "-gdcmtar.log");
    const std::string cmd = "gdcmtar -V --enhance -i '" + series + "' -o '" + out + "' > '" + log + "' 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd << ":\n" << test::readFile(log);
    std::string multi;
    if (fs::exists(out))
        for (const auto& e : fs::recursive_directory_iterator(out))
            if (e.is_regular_file() && e.path().filename() == "new.dcm") multi = e.path().string();
    EXPECT_FALSE(multi.empty()) << "gdcmtar wrote no new.dcm under " << out << ":\n" << test::readFile(log);
    const std::string alone = dir.file(name + "-multiframe.dcm");
    if (!multi.empty()) fs::copy_file(multi, alone);
    return alone;
}

void expectSameVolume(const std::string& multi, const std::string& series) {
    auto a = openVolume(multi), b = openVolume(series);
    const auto &va = a->info(), &vb = b->info();
    EXPECT_EQ(va.dims, vb.dims);
    EXPECT_EQ(va.type, vb.type);
    for (int i = 0; i < 3; ++i) {
        EXPECT_NEAR(va.spacing[i], vb.spacing[i], 1e-6) << i;
        EXPECT_NEAR(va.origin[i], vb.origin[i], 1e-4) << i;
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(va.axes[i][c], vb.axes[i][c], 1e-6) << i << "," << c;
    }
    EXPECT_EQ(readAll(*a), readAll(*b)) << multi << " and " << series << " hold different voxels";
}

// Five frames of kW x kH, oblique, rescaled like writeCt's slices, as one
// file of SOP class `sop` written by GDCM's ImageWriter (for the enhanced
// classes its helper writes each frame's Plane Position and the shared
// Pixel Value Transformation).
void writeMultiFrame(const std::string& path, const std::vector<uint16_t>& px, const std::string& sopClass) {
    const Oblique o;
    gdcm::ImageWriter w;
    gdcm::Image& im = w.GetImage();
    im.SetNumberOfDimensions(3);
    im.SetDimension(0, kW);
    im.SetDimension(1, kH);
    im.SetDimension(2, 5);
    gdcm::PixelFormat pf(gdcm::PixelFormat::UINT16);
    pf.SetBitsStored(12);
    pf.SetHighBit(11);
    im.SetPixelFormat(pf);
    im.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
    im.SetDirectionCosines(o.cosines);
    im.SetSpacing(0, 0.7);
    im.SetSpacing(1, 0.8);
    im.SetSpacing(2, 2.5);
    for (int a = 0; a < 3; ++a) im.SetOrigin(a, 10.0 * (a + 1));
    im.SetIntercept(-1024);
    im.SetSlope(1);
    gdcm::DataElement pixels(gdcm::Tag(0x7fe0, 0x0010));
    pixels.SetByteValue(reinterpret_cast<const char*>(px.data()), uint32_t(px.size() * 2));
    im.SetDataElement(pixels);
    gdcm::DataSet& ds = w.GetFile().GetDataSet();
    gdcm::Attribute<0x0008, 0x0016> sop;
    sop.SetValue(sopClass);
    ds.Replace(sop.GetAsDataElement());
    w.SetFileName(path.c_str());
    ASSERT_TRUE(w.Write()) << path;
}

TEST(Dicom, AMultiFrameFileReadsAsItsSeries) {
    test::ScratchDir dir;
    // An Enhanced CT file written by GDCM's ImageWriter (its helper writes
    // each frame's Plane Position and the shared Pixel Value
    // Transformation), beside the same five slices as a series.
    const Oblique o;
    const std::string series = dir.file("ct");
    fs::create_directories(series);
    std::vector<uint16_t> px;
    for (uint32_t z = 0; z < 5; ++z) {
        writeCt(series + "/IM" + std::to_string(z) + ".dcm", z, {2.5 * z}, o.cosines, o.normal);
        for (uint32_t y = 0; y < kH; ++y)
            for (uint32_t x = 0; x < kW; ++x) px.push_back(stored(x, y, z));
    }
    writeMultiFrame(dir.file("enhanced.dcm"), px, "1.2.840.10008.5.1.4.1.1.2.1");  // Enhanced CT Image Storage
    auto src = openVolume(dir.file("enhanced.dcm"));
    EXPECT_EQ(src->info().dims, (Dims{kW, kH, 5}));
    EXPECT_EQ(src->info().type, ValueType::I16) << "the frames' rescale (slope 1, intercept -1024) applied";
    expectSameVolume(dir.file("enhanced.dcm"), series);
    // The real MR stack of ../shared/data the same way.
    const std::string mr = test::sharedData("tcia_dicom_stack");
    if (mr.empty()) {
        std::printf("[ note ] ../shared/data/tcia_dicom_stack is absent: the Enhanced CT case alone ran\n");
        return;
    }
    expectSameVolume(enhance(dir, mr, "mr"), mr);
}

// Frames without positions (the Per-frame Functional Groups removed from an
// Enhanced CT file) are refused naming the sequence.
TEST(Dicom, MultiFrameWithoutFramePositionsIsRefused) {
    test::ScratchDir dir;
    writeMultiFrame(dir.file("full.dcm"), std::vector<uint16_t>(size_t(kW) * kH * 5, 7), "1.2.840.10008.5.1.4.1.1.2.1");
    gdcm::Reader r;
    r.SetFileName(dir.file("full.dcm").c_str());
    ASSERT_TRUE(r.Read());
    ASSERT_TRUE(r.GetFile().GetDataSet().FindDataElement(gdcm::Tag(0x5200, 0x9230))) << "GDCM wrote the groups";
    r.GetFile().GetDataSet().Remove(gdcm::Tag(0x5200, 0x9230));
    gdcm::Writer w;
    w.SetFile(r.GetFile());
    w.SetFileName(dir.file("stripped.dcm").c_str());
    ASSERT_TRUE(w.Write());
    try {
        openVolume(dir.file("stripped.dcm"));
        ADD_FAILURE() << "read frames without positions";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("PerFrameFunctionalGroupsSequence"), std::string::npos) << e.what();
    }
}

TEST(Dicom, FractionalSlopeGivesFloat) {
    test::ScratchDir dir;
    writeSeries(dir.file("ct"), {{0.0, "1.2.3", 0.5, -10}, {1.0, "1.2.3", 0.5, -10}});
    auto src = openVolume(dir.file("ct"));
    ASSERT_EQ(src->info().type, ValueType::F32);
    const auto voxels = readAll(*src);
    float v;
    std::memcpy(&v, voxels.data() + (size_t(kH) * kW + 3) * 4, 4);
    EXPECT_EQ(v, float(stored(3, 0, 1) * 0.5 - 10));
}

TEST(Dicom, IrregularSeriesAreRefusedNamingTheTag) {
    test::ScratchDir dir;
    const auto refused = [](const std::string& path, const std::string& field) {
        try {
            auto src = openVolume(path);
            ADD_FAILURE() << path << " accepted";
        } catch (const InputError& e) {
            EXPECT_EQ(e.field(), field) << e.what();
        }
    };
    writeSeries(dir.file("mixed"), {{0.0, "1.2.3"}, {1.0, "1.2.3"}, {2.0, "1.2.4"}});
    refused(dir.file("mixed"), "SeriesInstanceUID");
    writeSeries(dir.file("uneven"), {{0.0}, {1.0}, {3.0}});
    refused(dir.file("uneven"), "ImagePositionPatient");
    writeSeries(dir.file("twice"), {{0.0}, {1.0}, {1.0}});
    refused(dir.file("twice"), "ImagePositionPatient");
    fs::create_directories(dir.file("none"));
    test::writeFile(dir.file("none/readme.txt"), "no images here");
    refused(dir.file("none"), "file");
    const auto r = test::runSvi({"convert", dir.file("uneven"), dir.file("u.vdb")});
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_NE(r.output.find("ImagePositionPatient"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir.file("u.vdb")));
}

// A series given as its files (svi convert series/*.dcm out.vdb): in any
// order, the same volume as its folder; a file that is not a DICOM image,
// or of another series, refused naming it.
TEST(Dicom, AListOfFilesIsTheSeriesItsFolderIs) {
    test::ScratchDir dir;
    writeSeries(dir.file("ct"), {{2.0}, {0.0}, {3.0}, {1.0}});
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir.file("ct"))) files.push_back(e.path().string());
    std::sort(files.rbegin(), files.rend());
    auto fromFolder = openVolume(dir.file("ct"));
    auto fromFiles = openDicomFiles(files, {});
    EXPECT_EQ(fromFiles->info().dims, fromFolder->info().dims);
    EXPECT_EQ(fromFiles->info().origin, fromFolder->info().origin);
    EXPECT_EQ(fromFiles->info().axes, fromFolder->info().axes);
    EXPECT_EQ(readAll(*fromFiles), readAll(*fromFolder));

    test::writeFile(dir.file("notes.txt"), "not an image");
    try {
        auto bad = openDicomFiles({files[0], dir.file("notes.txt")}, {});
        ADD_FAILURE() << "a text file accepted";
    } catch (const InputError& e) {
        EXPECT_EQ(e.field(), "file");
        EXPECT_NE(std::string(e.what()).find("notes.txt"), std::string::npos) << e.what();
    }
    writeSeries(dir.file("other"), {{5.0, "1.2.9"}});
    try {
        auto bad = openDicomFiles({files[0], files[1], dir.file("other/IM3_0.dcm")}, {});
        ADD_FAILURE() << "two series accepted";
    } catch (const InputError& e) {
        EXPECT_EQ(e.field(), "SeriesInstanceUID") << e.what();
    }

    // On the command line: the files, then the store.
    std::vector<std::string> args = {"convert"};
    args.insert(args.end(), files.begin(), files.end());
    args.push_back(dir.file("list.vdb"));
    auto r = test::runSvi(args);
    ASSERT_EQ(r.exitCode, 0) << r.output;
    r = test::runSvi({"convert", dir.file("ct"), dir.file("folder.vdb")});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    r = test::runSvi({"compare", dir.file("list.vdb"), dir.file("folder.vdb")});
    EXPECT_EQ(r.exitCode, 0) << r.output;
    r = test::runSvi({"convert", files[0], dir.file("notes.txt"), dir.file("bad.vdb")});
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_NE(r.output.find("notes.txt"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir.file("bad.vdb")));
    r = test::runSvi({"convert", files[0]});
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_NE(r.output.find("STORE"), std::string::npos) << r.output;
}


// A data set without the 128-byte preamble and "DICM" (a slice of the
// series with them cut off, which GDCM would still guess its way through)
// is not read: on damaged input of that kind GDCM aborted or allocated
// 4 GiB (fuzz_dicom). Given by name it is refused naming the file and
// saying why; beside a series in its folder it is skipped.
TEST(Dicom, FilesWithoutThePreambleAreNotRead) {
    test::ScratchDir dir;
    writeSeries(dir.file("ct"), {{0.0}, {1.0}});
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir.file("ct"))) files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    const std::string bytes = test::readFile(files[0]);
    ASSERT_EQ(bytes.substr(128, 4), "DICM");
    test::writeFile(dir.file("bare.dcm"), bytes.substr(132));
    try {
        auto bad = openDicomFiles({dir.file("bare.dcm")}, {});
        ADD_FAILURE() << "a data set without the preamble accepted";
    } catch (const InputError& e) {
        EXPECT_EQ(e.field(), "file");
        EXPECT_NE(std::string(e.what()).find("bare.dcm"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("DICM"), std::string::npos) << e.what();
    }
    test::writeFile(dir.file("ct/bare.dcm"), bytes.substr(132));
    auto folder = openVolume(dir.file("ct"));
    EXPECT_EQ(folder->info().dims[2], 2u) << "the bare file beside the series is skipped";
}

// Files that pass our own Part 10 walk but make GDCM's assertions abort
// (fuzz findings, kept in the corpus): each is bad input naming the file, in
// the header scan or in the pixel decode, and this process goes on.
TEST(Dicom, FilesGdcmAbortsOnAreBadInputNamingThem) {
    int refused = 0, byTheChild = 0;
    for (const auto& e : fs::directory_iterator(SVI_FUZZ_CORPUS "/dicom")) {
        const std::string name = e.path().filename().string();
        if (name.rfind("regression-gdcm-crash-", 0) != 0) continue;
        try {
            auto v = openDicomFiles({e.path().string()}, {});
            std::vector<std::byte> slices(v->info().dims[0] * v->info().dims[1] * v->info().dims[2] *
                                          bytesOf(v->info().type));
            v->readSlices(v->info().dims[2], slices);
            ADD_FAILURE() << name << " read without an error";
        } catch (const InputError& err) {
            ++refused;
            EXPECT_NE(std::string(err.what()).find(name), std::string::npos) << err.what();
            byTheChild += std::string(err.what()).find("GDCM could not read it") != std::string::npos;
        }
    }
    std::printf("[ figures ] %d files GDCM aborts on refused, %d of them when its child process stopped\n", refused,
                byTheChild);
    EXPECT_EQ(refused, 10);
    EXPECT_GT(byTheChild, 0);
}

}  // namespace
}  // namespace svi
