// Writers of small files in the formats the importers read, for the importer
// and malformed-input tests. They write bytes directly (not through the
// importers' code) so a misreading importer cannot agree with its fixture.
#pragma once

#include <zlib.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

namespace svi::test {

/// Element bytes of `values`, in little or big byte order.
template <typename T>
std::string encode(const std::vector<T>& values, bool bigEndian = false) {
    std::string out(values.size() * sizeof(T), '\0');
    std::memcpy(out.data(), values.data(), out.size());
    if (bigEndian != (std::endian::native == std::endian::big))
        for (size_t i = 0; i < out.size(); i += sizeof(T)) std::reverse(out.begin() + i, out.begin() + i + sizeof(T));
    return out;
}

inline void writeGzip(const std::string& path, const std::string& data) {
    gzFile f = gzopen(path.c_str(), "wb");
    if (!f) throw std::runtime_error("gzopen " + path);
    if (!data.empty() && gzwrite(f, data.data(), unsigned(data.size())) != int(data.size()))
        throw std::runtime_error("gzwrite " + path);
    gzclose(f);
}

/// zlib-wrapped deflate data, as MetaImage's CompressedData holds.
inline std::string zlibCompress(const std::string& data) {
    uLongf size = compressBound(uLong(data.size()));
    std::string out(size, '\0');
    if (compress2(reinterpret_cast<Bytef*>(out.data()), &size, reinterpret_cast<const Bytef*>(data.data()),
                  uLong(data.size()), 6) != Z_OK)
        throw std::runtime_error("compress2");
    out.resize(size);
    return out;
}

struct NiftiHeader {
    std::array<int16_t, 8> dim{3, 1, 1, 1, 1, 1, 1, 1};
    int16_t datatype = 2;
    int16_t bitpix = 8;
    std::array<float, 8> pixdim{1, 1, 1, 1, 0, 0, 0, 0};
    float voxOffset = 352;
    float sclSlope = 0, sclInter = 0;
    std::array<float, 3> qoffset{0, 0, 0};
    int16_t qformCode = 1;                     // scanner coordinates
    std::array<float, 3> quatern{0, 0, 0};     // quatern_b, _c, _d
    int16_t sformCode = 0;
    std::array<std::array<float, 4>, 3> srow{};  // srow_x, srow_y, srow_z
    std::string magic{"n+1\0", 4};
    int32_t sizeofHdr = 348;
    bool bigEndian = false;
};

/// The 348-byte header plus the 4-byte extension flag (no extensions), padded
/// with zeros up to vox_offset when that lies further.
inline std::string niftiHeaderBytes(const NiftiHeader& h) {
    std::string b(352, '\0');
    auto put = [&](size_t offset, auto v) {
        std::string e = encode(std::vector<decltype(v)>{v}, h.bigEndian);
        std::memcpy(b.data() + offset, e.data(), e.size());
    };
    put(0, h.sizeofHdr);
    for (size_t i = 0; i < 8; ++i) put(40 + 2 * i, h.dim[i]);
    put(70, h.datatype);
    put(72, h.bitpix);
    for (size_t i = 0; i < 8; ++i) put(76 + 4 * i, h.pixdim[i]);
    put(108, h.voxOffset);
    put(112, h.sclSlope);
    put(116, h.sclInter);
    put(252, h.qformCode);
    put(254, h.sformCode);
    for (size_t i = 0; i < 3; ++i) put(256 + 4 * i, h.quatern[i]);
    for (size_t i = 0; i < 3; ++i) put(268 + 4 * i, h.qoffset[i]);
    for (size_t r = 0; r < 3; ++r)
        for (size_t c = 0; c < 4; ++c) put(280 + 16 * r + 4 * c, h.srow[r][c]);
    std::memcpy(b.data() + 344, h.magic.data(), std::min<size_t>(4, h.magic.size()));
    if (h.voxOffset > 352 && h.voxOffset < 1e6f) b.resize(size_t(h.voxOffset), '\0');
    return b;
}

/// Voxel values that differ along every axis and cover the type's range a bit:
/// element (x, y, z) of a dims[0] x dims[1] x dims[2] volume.
template <typename T>
std::vector<T> testPattern(uint64_t nx, uint64_t ny, uint64_t nz, double scale = 1, double offset = 0) {
    std::vector<T> v;
    v.reserve(nx * ny * nz);
    for (uint64_t z = 0; z < nz; ++z)
        for (uint64_t y = 0; y < ny; ++y)
            for (uint64_t x = 0; x < nx; ++x)
                v.push_back(T(double((x * 3 + y * 5 + z * 7) % 97) * scale + offset));
    return v;
}

}  // namespace svi::test
