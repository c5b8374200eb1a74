// NIfTI-1 single-file images (.nii, .nii.gz): a 348-byte binary header, then
// the voxels at vox_offset. A gzip-compressed file streams through zlib.
#include <cmath>
#include <cstring>
#include <map>

#include "sparse/affine.h"
#include "sparse/byte_stream.h"
#include "sparse/errors.h"
#include "sparse/importers.h"

namespace svi::sparse {

namespace {

constexpr size_t kHeaderBytes = 348;

// Field offsets of the NIfTI-1 header (nifti1.h).
constexpr size_t kSizeofHdr = 0, kDim = 40, kDatatype = 70, kBitpix = 72, kPixdim = 76,
                 kVoxOffset = 108, kSclSlope = 112, kSclInter = 116, kQformCode = 252, kSformCode = 254,
                 kQuaternB = 256, kQoffset = 268, kSrowX = 280, kMagic = 344;

class HeaderView {
public:
    HeaderView(const std::byte* data, bool swap) : data_(data), swap_(swap) {}

    template <typename T>
    T get(size_t offset) const {
        std::byte b[sizeof(T)];
        std::memcpy(b, data_ + offset, sizeof(T));
        if (swap_) swapBytesInPlace(b, sizeof(T));
        T v;
        std::memcpy(&v, b, sizeof(T));
        return v;
    }
    int16_t i16(size_t offset) const { return get<int16_t>(offset); }
    float f32(size_t offset) const { return get<float>(offset); }

private:
    const std::byte* data_;
    bool swap_;
};

bool isGzip(const std::string& path) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), std::fclose);
    unsigned char m[2] = {};
    return f && std::fread(m, 1, 2, f.get()) == 2 && m[0] == 0x1f && m[1] == 0x8b;
}

std::array<std::byte, kHeaderBytes> readHeaderBytes(const std::string& path, bool gzip) {
    std::array<std::byte, kHeaderBytes> h{};
    StreamSpec spec{path, "sizeof_hdr", 0, 0, kHeaderBytes, {}, {}};
    if (gzip) {
        openInflateStream(spec)->read(h);
        return h;
    }
    uint64_t size = fileSizeOf(path, "sizeof_hdr");
    if (size < kHeaderBytes)
        throw InputError(path, "sizeof_hdr",
                         "file has " + std::to_string(size) + " bytes, a NIfTI-1 header needs 348");
    openPlainStream(spec, true)->read(h);
    return h;
}

std::optional<ValueType> niftiType(int16_t code) {
    switch (code) {
    case 2: return ValueType::U8;
    case 4: return ValueType::I16;
    case 8: return ValueType::I32;
    case 16: return ValueType::F32;
    case 64: return ValueType::F64;
    case 256: return ValueType::I8;
    case 512: return ValueType::U16;
    case 768: return ValueType::U32;
    default: return std::nullopt;
    }
}

std::string niftiTypeName(int16_t code) {
    static const std::map<int16_t, const char*> kNames = {
        {1, "BINARY"},      {32, "COMPLEX64"},  {128, "RGB24"},     {1024, "INT64"},
        {1280, "UINT64"},   {1536, "FLOAT128"}, {1792, "COMPLEX128"}, {2048, "COMPLEX256"},
        {2304, "RGBA32"},
    };
    auto it = kNames.find(code);
    return it == kNames.end() ? "unknown" : it->second;
}

// Byte order follows from sizeof_hdr, which must read 348 one way or the other.
bool needsSwap(const std::string& path, const std::array<std::byte, kHeaderBytes>& raw) {
    for (bool swap : {false, true}) {
        int32_t s = HeaderView(raw.data(), swap).get<int32_t>(kSizeofHdr);
        if (s == 348) return swap;
        if (s == 540) throw InputError(path, "sizeof_hdr", "NIfTI-2 files are not supported");
    }
    throw InputError(path, "sizeof_hdr", "is not 348 in either byte order: not a NIfTI-1 file");
}

void checkMagic(const std::string& path, const std::array<std::byte, kHeaderBytes>& raw) {
    const char* m = reinterpret_cast<const char*>(raw.data() + kMagic);
    if (std::memcmp(m, "n+1\0", 4) == 0) return;
    if (std::memcmp(m, "ni1\0", 4) == 0)
        throw InputError(path, "magic",
                         "'ni1' is a header with a separate .img file; svi reads single-file .nii");
    throw InputError(path, "magic", "expected 'n+1' (a single-file NIfTI-1 image)");
}

Dims readDims(const std::string& path, const HeaderView& h) {
    int16_t rank = h.i16(kDim);
    int16_t d4 = h.i16(kDim + 8);
    if (rank != 3 && !(rank == 4 && d4 == 1))
        throw InputError(path, "dim",
                         "dim[0] is " + std::to_string(rank) +
                             (rank == 4 ? " with dim[4] = " + std::to_string(d4) : std::string()) +
                             "; svi reads 3D volumes (dim[0] = 3, or 4 with dim[4] = 1)");
    Dims d{};
    for (size_t a = 0; a < 3; ++a) {
        int16_t v = h.i16(kDim + 2 * (a + 1));
        if (v <= 0)
            throw InputError(path, "dim",
                             "dim[" + std::to_string(a + 1) + "] is " + std::to_string(v) +
                                 ", sizes must be positive");
        d[a] = uint64_t(v);
    }
    return d;
}

float pixdim(const std::string& path, const HeaderView& h, size_t a) {
    float s = h.f32(kPixdim + 4 * (a + 1));
    if (!std::isfinite(s) || s <= 0)
        throw InputError(path, "pixdim",
                         "pixdim[" + std::to_string(a + 1) + "] is " + numberText(s) +
                             ", spacing must be finite and positive");
    return s;
}

// The index-to-world map by the NIfTI-1 standard's three methods (nifti1.h),
// in its world frame (RAS+, which svi keeps as its own):
//   sform_code > 0: x = srow_x . (i, j, k, 1), likewise y and z (method 3);
//   else qform_code > 0: x = R (pixdim[1] i, pixdim[2] j, qfac pixdim[3] k) + qoffset,
//     R from the unit quaternion (a, b, c, d), qfac = pixdim[0] (0 read as 1) (method 2);
//   else x = pixdim * (i, j, k) (method 1, "for backwards compatibility"; no origin).
// The sform wins where both are set: it is the general affine a tool that
// resampled or registered the image wrote, the qform a rigid approximation.
void readGeometry(const std::string& path, const HeaderView& h, VolumeInfo& info) {
    const int16_t sformCode = h.i16(kSformCode), qformCode = h.i16(kQformCode);
    std::array<Vec3d, 3> columns{};
    if (sformCode > 0) {
        for (size_t r = 0; r < 3; ++r) {
            const std::string row = std::string("srow_") + char('x' + r);
            for (size_t c = 0; c < 4; ++c) {
                const double v = h.f32(kSrowX + 16 * r + 4 * c);
                if (!std::isfinite(v)) throw InputError(path, row, "is not finite (sform_code " + std::to_string(sformCode) + ")");
                if (c < 3) columns[c][r] = v;
                else info.origin[r] = v;
            }
        }
        setAxesFromColumns(columns, info, path, "srow_x/srow_y/srow_z");
        info.worldFrame = "RAS";
        return;
    }
    Vec3d spacing{};
    for (size_t a = 0; a < 3; ++a) spacing[a] = pixdim(path, h, a);
    if (qformCode <= 0) {
        info.spacing = spacing;
        info.origin = {0, 0, 0};
        return;
    }
    double b = h.f32(kQuaternB), c = h.f32(kQuaternB + 4), d = h.f32(kQuaternB + 8);
    for (size_t a = 0; a < 3; ++a) {
        info.origin[a] = h.f32(kQoffset + 4 * a);
        if (!std::isfinite(info.origin[a]))
            throw InputError(path, std::string("qoffset_") + char('x' + a), "is not finite");
    }
    if (!std::isfinite(b) || !std::isfinite(c) || !std::isfinite(d))
        throw InputError(path, "quatern_b/quatern_c/quatern_d", "is not finite");
    // a = sqrt(1 - b^2 - c^2 - d^2); a (b, c, d) slightly longer than 1 from
    // float rounding is normalised to a 180-degree rotation, as nifti1_io does.
    double a = 1.0 - (b * b + c * c + d * d);
    if (a < 1e-7) {
        const double n = std::sqrt(b * b + c * c + d * d);
        if (n > 1 + 1e-3)
            throw InputError(path, "quatern_b/quatern_c/quatern_d",
                             "(" + numberText(b) + ", " + numberText(c) + ", " + numberText(d) +
                                 ") is longer than 1: not a unit quaternion's vector part");
        b /= n, c /= n, d /= n, a = 0;
    } else {
        a = std::sqrt(a);
    }
    const double R[3][3] = {{a * a + b * b - c * c - d * d, 2 * b * c - 2 * a * d, 2 * b * d + 2 * a * c},
                            {2 * b * c + 2 * a * d, a * a + c * c - b * b - d * d, 2 * c * d - 2 * a * b},
                            {2 * b * d - 2 * a * c, 2 * c * d + 2 * a * b, a * a + d * d - c * c - b * b}};
    const float pd0 = h.f32(kPixdim);
    if (!std::isfinite(pd0)) throw InputError(path, "pixdim", "pixdim[0] (qfac) is not finite");
    const double qfac = pd0 < 0 ? -1.0 : 1.0;  // the standard: 0 is read as 1
    for (size_t col = 0; col < 3; ++col)
        for (size_t r = 0; r < 3; ++r) columns[col][r] = R[r][col] * spacing[col] * (col == 2 ? qfac : 1.0);
    setAxesFromColumns(columns, info, path, "quatern_b/quatern_c/quatern_d");
    info.worldFrame = "RAS";
}

}  // namespace

std::unique_ptr<SlabSource> openNifti(const std::string& path, const ImportOptions& opts) {
    const bool gzip = isGzip(path);
    const auto raw = readHeaderBytes(path, gzip);
    const bool swap = needsSwap(path, raw);
    checkMagic(path, raw);
    const HeaderView h(raw.data(), swap);

    VolumeInfo info;
    info.sourcePath = path;
    info.sourceFormat = "nifti";
    info.dims = readDims(path, h);

    const int16_t datatype = h.i16(kDatatype);
    auto stored = niftiType(datatype);
    if (!stored)
        throw InputError(path, "datatype",
                         "unsupported datatype " + std::to_string(datatype) + " (" +
                             niftiTypeName(datatype) + ")");
    if (h.i16(kBitpix) != int16_t(8 * bytesOf(*stored)))
        throw InputError(path, "bitpix",
                         "is " + std::to_string(h.i16(kBitpix)) + " but datatype " +
                             std::to_string(datatype) + " has " + std::to_string(8 * bytesOf(*stored)));
    const uint64_t storedBytes = checkedVolumeBytes(info.dims, *stored, path, "dim");

    readGeometry(path, h, info);

    const float voxOffset = h.f32(kVoxOffset);
    if (!std::isfinite(voxOffset) || voxOffset < float(kHeaderBytes) || voxOffset > 1e15f ||
        voxOffset != std::floor(voxOffset))
        throw InputError(path, "vox_offset",
                         "is " + numberText(voxOffset) + ", must be a whole number of at least 348");

    // Scaling: a slope of 0 means "no scaling" in NIfTI, and 1/0 is the
    // identity; both keep the stored type. Any other slope/intercept yields
    // f32 values v * scl_slope + scl_inter, which is what the data means.
    SampleConversion conv;
    conv.stored = *stored;
    conv.swapBytes = swap;
    const float slope = h.f32(kSclSlope), inter = h.f32(kSclInter);
    if (!std::isfinite(slope)) throw InputError(path, "scl_slope", "is not a finite number");
    if (slope != 0 && !std::isfinite(inter)) throw InputError(path, "scl_inter", "is not a finite number");
    info.type = *stored;
    if (slope != 0 && !(slope == 1 && inter == 0)) {
        conv.scale = true;
        conv.slope = slope;
        conv.intercept = inter;
        info.type = ValueType::F32;
    }
    finishInfo(info, opts, path, "pixdim");

    StreamSpec spec{path, "dim", 0, uint64_t(voxOffset), storedBytes, "vox_offset", {}};
    auto stream = gzip ? openInflateStream(spec) : openPlainStream(spec);
    return streamSource(std::move(info), std::move(stream), conv);
}

}  // namespace svi::sparse
