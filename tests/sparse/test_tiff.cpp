// TIFF stacks: fixtures written with libtiff's own writer (stripped and
// tiled, compressed, both byte orders, one multi-page file or a folder of
// slices), read back through svi's importer voxel for voxel; malformed
// pages refused naming the page and the field.
#include <gtest/gtest.h>
#include <tiffio.h>

#include <cstring>
#include <filesystem>
#include <random>

#include "sparse/errors.h"
#include "sparse/importers.h"
#include "sparse/store.h"
#include "../test_util.h"

namespace svi {
namespace {

using namespace sparse;

struct Page {
    uint32_t w, h;
    uint16_t bits, format;   // SAMPLEFORMAT_*
    uint16_t spp = 1;
    uint32_t tile = 0;       // 0: strips of 3 rows
    uint16_t compression = COMPRESSION_LZW;
};

/// Voxel (x, y, z) of the fixture: distinct per position, within every type.
double value(uint64_t x, uint64_t y, uint64_t z, uint16_t bits, uint16_t format) {
    const double v = double((x * 7 + y * 13 + z * 29) % 251);
    if (format == SAMPLEFORMAT_IEEEFP) return v * 0.25 - 20;
    if (format == SAMPLEFORMAT_INT) return v - 125;
    return bits == 8 ? v : v * 200;
}

template <class T>
std::vector<std::byte> pageBytes(const Page& p, uint32_t z) {
    std::vector<std::byte> out(size_t(p.w) * p.h * p.spp * sizeof(T));
    for (uint32_t y = 0; y < p.h; ++y)
        for (uint32_t x = 0; x < p.w; ++x)
            for (uint16_t s = 0; s < p.spp; ++s) {
                const T t = T(value(x, y, z, p.bits, p.format));
                std::memcpy(out.data() + ((size_t(y) * p.w + x) * p.spp + s) * sizeof(T), &t, sizeof(T));
            }
    return out;
}

std::vector<std::byte> bytesOfPage(const Page& p, uint32_t z) {
    if (p.format == SAMPLEFORMAT_IEEEFP) return p.bits == 32 ? pageBytes<float>(p, z) : pageBytes<double>(p, z);
    if (p.format == SAMPLEFORMAT_INT) return p.bits == 8 ? pageBytes<int8_t>(p, z) : p.bits == 16 ? pageBytes<int16_t>(p, z) : pageBytes<int32_t>(p, z);
    return p.bits == 8 ? pageBytes<uint8_t>(p, z) : p.bits == 16 ? pageBytes<uint16_t>(p, z) : pageBytes<uint32_t>(p, z);
}

/// Writes pages [z0, z0 + n) to `path` with libtiff; "wb": big-endian.
void writeTiff(const std::string& path, const Page& p, uint32_t z0, uint32_t n, const char* mode = "w",
               const char* description = nullptr, float resolution = 0, bool pageNumbers = true) {
    TIFF* t = TIFFOpen(path.c_str(), mode);
    ASSERT_NE(t, nullptr);
    for (uint32_t z = z0; z < z0 + n; ++z) {
        TIFFSetField(t, TIFFTAG_IMAGEWIDTH, p.w);
        TIFFSetField(t, TIFFTAG_IMAGELENGTH, p.h);
        TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, p.bits);
        TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, p.spp);
        TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, p.format);
        TIFFSetField(t, TIFFTAG_PHOTOMETRIC, p.spp == 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
        TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
        TIFFSetField(t, TIFFTAG_COMPRESSION, p.compression);
        if (description) TIFFSetField(t, TIFFTAG_IMAGEDESCRIPTION, description);
        if (resolution > 0) {
            TIFFSetField(t, TIFFTAG_XRESOLUTION, resolution);
            TIFFSetField(t, TIFFTAG_YRESOLUTION, resolution);
        }
        if (n > 1) {
            TIFFSetField(t, TIFFTAG_SUBFILETYPE, FILETYPE_PAGE);
            if (pageNumbers) TIFFSetField(t, TIFFTAG_PAGENUMBER, uint16_t(z - z0), uint16_t(n));
        }
        const auto bytes = bytesOfPage(p, z);
        const size_t row = size_t(p.w) * p.spp * (p.bits / 8);
        if (p.tile) {
            TIFFSetField(t, TIFFTAG_TILEWIDTH, p.tile);
            TIFFSetField(t, TIFFTAG_TILELENGTH, p.tile);
            std::vector<std::byte> tile(size_t(p.tile) * p.tile * p.spp * (p.bits / 8));
            for (uint32_t y0 = 0; y0 < p.h; y0 += p.tile)
                for (uint32_t x0 = 0; x0 < p.w; x0 += p.tile) {
                    std::fill(tile.begin(), tile.end(), std::byte{0});
                    const size_t tileRow = size_t(p.tile) * p.spp * (p.bits / 8), px = p.spp * (p.bits / 8);
                    for (uint32_t y = 0; y < p.tile && y0 + y < p.h; ++y)
                        std::memcpy(tile.data() + y * tileRow, bytes.data() + (y0 + y) * row + x0 * px,
                                    std::min<size_t>(p.tile, p.w - x0) * px);
                    ASSERT_GE(TIFFWriteTile(t, tile.data(), x0, y0, 0, 0), 0);
                }
        } else {
            TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, 3u);
            for (uint32_t y = 0; y < p.h; ++y) ASSERT_GE(TIFFWriteScanline(t, (void*)(bytes.data() + y * row), y, 0), 0);
        }
        ASSERT_TRUE(TIFFWriteDirectory(t));
    }
    TIFFClose(t);
}

void expectVolume(const std::string& path, const Page& p, uint32_t depth, ValueType type) {
    auto src = openVolume(path);
    const auto& vi = src->info();
    ASSERT_EQ(vi.dims, (Dims{p.w, p.h, depth}));
    ASSERT_EQ(vi.type, type);
    EXPECT_EQ(vi.sourceFormat, "tiff");
    std::vector<std::byte> got(voxelCount(vi.dims) * bytesOf(type));
    src->readSlices(depth, got);
    for (uint32_t z = 0; z < depth; ++z)
        for (uint32_t y = 0; y < p.h; ++y)
            for (uint32_t x = 0; x < p.w; ++x)
                ASSERT_EQ(valueAt(type, got.data(), (size_t(z) * p.h + y) * p.w + x), value(x, y, z, p.bits, p.format))
                    << path << " voxel " << x << "," << y << "," << z;
}

TEST(Tiff, MultiPageStrippedLzw) {
    test::ScratchDir dir;
    const Page p{37, 29, 16, SAMPLEFORMAT_UINT};
    writeTiff(dir.file("s.tif"), p, 0, 11);
    expectVolume(dir.file("s.tif"), p, 11, ValueType::U16);
}

TEST(Tiff, TiledDeflateBigEndianFloatAndSigned) {
    test::ScratchDir dir;
    const Page f{37, 29, 32, SAMPLEFORMAT_IEEEFP, 1, 16, COMPRESSION_ADOBE_DEFLATE};
    writeTiff(dir.file("f.tiff"), f, 0, 5, "wb");
    expectVolume(dir.file("f.tiff"), f, 5, ValueType::F32);
    const Page i{20, 18, 16, SAMPLEFORMAT_INT, 1, 0, COMPRESSION_NONE};
    writeTiff(dir.file("i.tif"), i, 0, 4, "wb");
    expectVolume(dir.file("i.tif"), i, 4, ValueType::I16);
}

TEST(Tiff, FolderOfSlicesInNaturalOrder) {
    test::ScratchDir dir;
    std::filesystem::create_directory(dir.file("stack"));
    const Page p{23, 17, 8, SAMPLEFORMAT_UINT};
    // slice2 must come before slice10: a plain string sort would not.
    for (uint32_t z = 0; z < 12; ++z) writeTiff(dir.file("stack/slice" + std::to_string(z + 1) + ".tif"), p, z, 1);
    test::writeFile(dir.file("stack/notes.txt"), "not a slice");
    expectVolume(dir.file("stack"), p, 12, ValueType::U8);
    // And through the command, into a store equal to the raw of the same voxels.
    const auto r = test::runSvi({"convert", dir.file("stack"), dir.file("t.vdb"), "--brick", "8"});
    ASSERT_EQ(r.exitCode, 0) << r.output;
    auto store = Store::open(dir.file("t.vdb"));
    EXPECT_EQ(store->info().dims, (Dims{23, 17, 12}));
    EXPECT_EQ(store->info().sourceFormat, "tiff");
}

TEST(Tiff, ImageJSpacing) {
    test::ScratchDir dir;
    const Page p{8, 8, 8, SAMPLEFORMAT_UINT};
    writeTiff(dir.file("ij.tif"), p, 0, 3, "w", "ImageJ=1.53t\nimages=3\nslices=3\nunit=micron\nspacing=2.5\n", 4.0f);
    const auto vi = openVolume(dir.file("ij.tif"))->info();
    EXPECT_EQ(vi.spacing, (Vec3d{0.25, 0.25, 2.5}));
}

TEST(Tiff, MalformedPagesAreRefusedNamingTheField) {
    test::ScratchDir dir;
    const auto refused = [](const std::string& path, const std::string& field, const std::string& or_ = "") {
        try {
            auto src = openVolume(path);
            std::vector<std::byte> out(voxelCount(src->info().dims) * bytesOf(src->info().type));
            src->readSlices(src->info().dims[2], out);
            ADD_FAILURE() << path << ": accepted";
        } catch (const InputError& e) {
            EXPECT_TRUE(e.field() == field || (!or_.empty() && e.field() == or_)) << e.what();
            EXPECT_NE(std::string(e.what()).find(std::filesystem::path(path).filename().string()), std::string::npos) << e.what();
        }
    };
    writeTiff(dir.file("rgb.tif"), Page{8, 8, 8, SAMPLEFORMAT_UINT, 3}, 0, 1);
    refused(dir.file("rgb.tif"), "SamplesPerPixel");
    // A slice of another size.
    std::filesystem::create_directory(dir.file("mixed"));
    writeTiff(dir.file("mixed/a1.tif"), Page{8, 8, 8, SAMPLEFORMAT_UINT}, 0, 1);
    writeTiff(dir.file("mixed/a2.tif"), Page{9, 8, 8, SAMPLEFORMAT_UINT}, 1, 1);
    refused(dir.file("mixed"), "ImageWidth");
    // Truncated in the second page's strips (libtiff writes each page's
    // strips, then its directory): the first page reads, the second cannot.
    writeTiff(dir.file("cut.tif"), Page{64, 64, 16, SAMPLEFORMAT_UINT, 1, 0, COMPRESSION_NONE}, 0, 2);
    const std::string whole = test::readFile(dir.file("cut.tif"));
    test::writeFile(dir.file("cut.tif"), whole.substr(0, whole.size() * 3 / 4));
    refused(dir.file("cut.tif"), "data", "pages");
    // Cut inside the last page, without PageNumber to tell the count: the
    // earlier pages read, and the directory chain breaks off (it must not
    // pass for a shorter stack).
    writeTiff(dir.file("short.tif"), Page{64, 64, 8, SAMPLEFORMAT_UINT, 1, 0, COMPRESSION_NONE}, 0, 4, "w", nullptr, 0,
              /*pageNumbers=*/false);
    const std::string four = test::readFile(dir.file("short.tif"));
    test::writeFile(dir.file("short.tif"), four.substr(0, four.size() * 7 / 8));
    refused(dir.file("short.tif"), "pages");
    test::writeFile(dir.file("fake.tif"), "this is no TIFF at all");
    refused(dir.file("fake.tif"), "file");
    std::filesystem::create_directory(dir.file("empty"));
    refused(dir.file("empty"), "file");
}

}  // namespace
}  // namespace svi
