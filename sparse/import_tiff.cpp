// TIFF stacks, as microscopy and many CT exporters write them: one
// multi-page file (each page a z-slice), or a folder of single-page files
// taken in natural name order (slice2 before slice10). Read through libtiff,
// which undoes compression and byte order; stripped and tiled pages both.
//
// Pages must be one-channel grey (SamplesPerPixel 1) of 8, 16, 32 or 64 bits,
// unsigned, signed or float, all of one size and type. Spacing: 1 unless the
// file is an ImageJ stack, whose XResolution/YResolution hold pixels per unit
// and whose ImageDescription holds "spacing=" for z (in the same unit); or
// --spacing. TIFF carries no world orientation: the frame is "as stored".
#include <tiffio.h>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <vector>

#include "sparse/byte_stream.h"
#include "sparse/errors.h"
#include "sparse/importers.h"

namespace svi::sparse {

namespace {

namespace fs = std::filesystem;

/// libtiff reports through global handlers; the last message of this thread
/// becomes the InputError's text.
thread_local std::string tLastTiffMessage;

void onTiffMessage(const char* module, const char* fmt, va_list ap) {
    char buf[512];
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    tLastTiffMessage = (module ? std::string(module) + ": " : std::string()) + buf;
}

struct TiffCloser {
    void operator()(TIFF* t) const { TIFFClose(t); }
};
using TiffPtr = std::unique_ptr<TIFF, TiffCloser>;

TiffPtr openTiff(const std::string& path) {
    TIFFSetErrorHandler(onTiffMessage);
    TIFFSetWarningHandler(nullptr);  // unknown tags and the like: nothing a user must act on
    tLastTiffMessage.clear();
    TIFF* t = TIFFOpen(path.c_str(), "r");
    if (!t) throw InputError(path, "file", "not a readable TIFF file" + (tLastTiffMessage.empty() ? std::string() : " (" + tLastTiffMessage + ")"));
    return TiffPtr(t);
}

/// Natural order: digit runs compare as numbers.
bool naturalLess(const std::string& a, const std::string& b) {
    size_t i = 0, j = 0;
    while (i < a.size() && j < b.size()) {
        if (std::isdigit((unsigned char)a[i]) && std::isdigit((unsigned char)b[j])) {
            size_t ie = i, je = j;
            while (ie < a.size() && std::isdigit((unsigned char)a[ie])) ++ie;
            while (je < b.size() && std::isdigit((unsigned char)b[je])) ++je;
            std::string na = a.substr(i, ie - i), nb = b.substr(j, je - j);
            na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
            nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
            if (na.size() != nb.size()) return na.size() < nb.size();
            if (na != nb) return na < nb;
            i = ie;
            j = je;
        } else {
            if (a[i] != b[j]) return a[i] < b[j];
            ++i;
            ++j;
        }
    }
    return a.size() - i < b.size() - j;
}

struct PageFormat {
    uint32_t width = 0, height = 0;
    ValueType type = ValueType::U8;
    friend bool operator==(const PageFormat&, const PageFormat&) = default;
};

/// The current page's size and type; throws naming the page and the field.
PageFormat pageFormat(TIFF* t, const std::string& where) {
    PageFormat p;
    uint16_t spp = 1, bits = 8, format = SAMPLEFORMAT_UINT, planar = PLANARCONFIG_CONTIG;
    if (!TIFFGetField(t, TIFFTAG_IMAGEWIDTH, &p.width) || !TIFFGetField(t, TIFFTAG_IMAGELENGTH, &p.height))
        throw InputError(where, "ImageWidth", "the page has no size");
    TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLESPERPIXEL, &spp);
    TIFFGetFieldDefaulted(t, TIFFTAG_BITSPERSAMPLE, &bits);
    TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLEFORMAT, &format);
    TIFFGetFieldDefaulted(t, TIFFTAG_PLANARCONFIG, &planar);
    if (p.width == 0 || p.height == 0) throw InputError(where, "ImageWidth", "the page is empty");
    if (spp != 1)
        throw InputError(where, "SamplesPerPixel",
                         std::to_string(spp) + " samples per pixel; svi reads one-channel (grey) volumes");
    const bool isInt = format == SAMPLEFORMAT_INT, isFloat = format == SAMPLEFORMAT_IEEEFP;
    if (format != SAMPLEFORMAT_UINT && !isInt && !isFloat)
        throw InputError(where, "SampleFormat", "sample format " + std::to_string(format) + " is not unsigned, signed or float");
    switch (bits) {
    case 8: p.type = isFloat ? ValueType::U8 : isInt ? ValueType::I8 : ValueType::U8; break;
    case 16: p.type = isInt ? ValueType::I16 : ValueType::U16; break;
    case 32: p.type = isFloat ? ValueType::F32 : isInt ? ValueType::I32 : ValueType::U32; break;
    case 64: p.type = ValueType::F64; break;
    default: throw InputError(where, "BitsPerSample", std::to_string(bits) + " bits per sample; svi reads 8, 16, 32 and 64");
    }
    if ((isFloat && bits != 32 && bits != 64) || (!isFloat && bits == 64))
        throw InputError(where, "BitsPerSample", std::to_string(bits) + "-bit " + (isFloat ? "float" : "integer") +
                                                     " samples are not read (float: 32, 64; integer: 8, 16, 32)");
    return p;
}

/// Reads the current page into `out` (width * height samples, x fastest).
void readPage(TIFF* t, const PageFormat& p, std::span<std::byte> out, const std::string& where) {
    const size_t vb = bytesOf(p.type);
    tLastTiffMessage.clear();
    const auto fail = [&](const std::string& what) {
        throw InputError(where, "data", what + (tLastTiffMessage.empty() ? std::string() : ": " + tLastTiffMessage));
    };
    if (TIFFIsTiled(t)) {
        uint32_t tw = 0, th = 0;
        TIFFGetField(t, TIFFTAG_TILEWIDTH, &tw);
        TIFFGetField(t, TIFFTAG_TILELENGTH, &th);
        if (tw == 0 || th == 0 || tw > (1u << 16) || th > (1u << 16)) fail("bad tile size");
        std::vector<std::byte> tile(TIFFTileSize(t));
        if (tile.size() < size_t(tw) * th * vb) fail("tile smaller than its size says");
        for (uint32_t y0 = 0; y0 < p.height; y0 += th)
            for (uint32_t x0 = 0; x0 < p.width; x0 += tw) {
                if (TIFFReadTile(t, tile.data(), x0, y0, 0, 0) < 0) fail("cannot read the tile at " + std::to_string(x0) + "," + std::to_string(y0));
                const uint32_t w = std::min(tw, p.width - x0), h = std::min(th, p.height - y0);
                for (uint32_t y = 0; y < h; ++y)
                    std::memcpy(out.data() + ((size_t(y0) + y) * p.width + x0) * vb, tile.data() + size_t(y) * tw * vb, size_t(w) * vb);
            }
    } else {
        if (size_t(TIFFScanlineSize(t)) != size_t(p.width) * vb) fail("scanline size does not match the width");
        for (uint32_t y = 0; y < p.height; ++y)
            if (TIFFReadScanline(t, out.data() + size_t(y) * p.width * vb, y, 0) < 0) fail("cannot read row " + std::to_string(y));
    }
}

/// ImageJ's stacks: "ImageJ=...\nimages=N\nslices=N\nunit=micron\nspacing=2.5\n".
std::optional<Vec3d> imageJSpacing(TIFF* t) {
    char* desc = nullptr;
    if (!TIFFGetField(t, TIFFTAG_IMAGEDESCRIPTION, &desc) || !desc || std::strncmp(desc, "ImageJ=", 7) != 0) return {};
    float xres = 0, yres = 0;
    if (!TIFFGetField(t, TIFFTAG_XRESOLUTION, &xres) || !TIFFGetField(t, TIFFTAG_YRESOLUTION, &yres) || !(xres > 0) || !(yres > 0))
        return {};
    Vec3d s{1.0 / xres, 1.0 / yres, 1.0};
    if (const char* sp = std::strstr(desc, "\nspacing=")) {
        const double z = std::atof(sp + 9);
        if (z > 0 && std::isfinite(z)) s[2] = z;
    }
    return s;
}

class TiffSource : public SlabSource {
public:
    TiffSource(VolumeInfo info, std::vector<std::string> files, PageFormat page)
        : info_(std::move(info)), files_(std::move(files)), page_(page) {}

    const VolumeInfo& info() const override { return info_; }

    void readSlices(uint64_t count, std::span<std::byte> out) override {
        const size_t slice = size_t(page_.width) * page_.height * bytesOf(page_.type);
        for (uint64_t k = 0; k < count; ++k) {
            const uint64_t z = slicesRead_ + k;
            // One file: pages in turn. A folder: page 0 of each file.
            const std::string& file = files_.size() == 1 ? files_[0] : files_[z];
            if (!tiff_ || file != openFile_) {
                tiff_ = openTiff(file);
                openFile_ = file;
            } else if (!TIFFReadDirectory(tiff_.get())) {
                throw InputError(file, "pages", "page " + std::to_string(z) + " cannot be read");
            }
            const std::string where = files_.size() == 1 ? file + " (page " + std::to_string(z) + ")" : file;
            if (!(pageFormat(tiff_.get(), where) == page_))
                throw InputError(where, "ImageWidth", "size or sample type differs from the first page's (" +
                                                          std::to_string(page_.width) + "x" + std::to_string(page_.height) +
                                                          " " + std::string(nameOf(page_.type)) + ")");
            readPage(tiff_.get(), page_, out.subspan(k * slice, slice), where);
        }
        slicesRead_ += count;
    }

private:
    VolumeInfo info_;
    std::vector<std::string> files_;
    PageFormat page_;
    TiffPtr tiff_;
    std::string openFile_;
};

}  // namespace

std::unique_ptr<SlabSource> openTiff(const std::string& path, const ImportOptions& opts) {
    std::vector<std::string> files;
    if (fs::is_directory(path)) {
        for (const auto& e : fs::directory_iterator(path)) {
            std::string ext = e.path().extension().string();
            std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
            if (e.is_regular_file() && (ext == ".tif" || ext == ".tiff")) files.push_back(e.path().string());
        }
        if (files.empty()) throw InputError(path, "file", "the folder holds no .tif or .tiff files");
        std::sort(files.begin(), files.end(), naturalLess);
    } else {
        files.push_back(path);
    }
    auto first = openTiff(files[0]);
    const PageFormat page = pageFormat(first.get(), files[0]);
    uint64_t slices = files.size();
    if (files.size() == 1) {
        tLastTiffMessage.clear();
        slices = TIFFNumberOfDirectories(first.get());
        if (slices == 0) throw InputError(path, "pages", "the file has no pages");
        // A page whose directory lies past the end (a cut file) ends the
        // chain early; libtiff says so, and the stack would read short.
        if (!tLastTiffMessage.empty())
            throw InputError(path, "pages", "the chain of page directories breaks after " + std::to_string(slices) +
                                                " pages (truncated?): " + tLastTiffMessage);
        // A cut file loses its last pages' directories, and reads as a
        // shorter stack: the page count the writer recorded tells.
        uint16_t page = 0, pages = 0;
        if (TIFFGetField(first.get(), TIFFTAG_PAGENUMBER, &page, &pages) && pages > slices)
            throw InputError(path, "pages", "the file says it has " + std::to_string(pages) + " pages, but " +
                                                std::to_string(slices) + " can be read (truncated?)");
    }
    VolumeInfo info;
    info.dims = {page.width, page.height, slices};
    info.type = page.type;
    info.sourcePath = path;
    info.sourceFormat = "tiff";
    if (auto s = imageJSpacing(first.get())) info.spacing = *s;
    checkedVolumeBytes(info.dims, info.type, path, "ImageWidth");
    finishInfo(info, opts, path, "--spacing");
    return std::make_unique<TiffSource>(std::move(info), std::move(files), page);
}

}  // namespace svi::sparse
