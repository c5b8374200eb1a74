#include "shared_oracle.h"

#include <openvdb/openvdb.h>
#include <zlib.h>

#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "../test_util.h"

namespace svi::test {
namespace {

using sparse::ValueType;

std::vector<std::byte> fileBytes(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    if (!f) throw std::runtime_error("cannot read " + path);
    std::vector<char> c((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    std::vector<std::byte> out(c.size());
    std::memcpy(out.data(), c.data(), c.size());
    return out;
}

std::vector<std::byte> gunzip(const std::string& path) {
    gzFile g = gzopen(path.c_str(), "rb");
    if (!g) throw std::runtime_error("cannot open " + path);
    std::vector<std::byte> out;
    std::byte buf[1 << 16];
    int n;
    while ((n = gzread(g, buf, sizeof buf)) > 0) out.insert(out.end(), buf, buf + n);
    gzclose(g);
    if (n < 0) throw std::runtime_error("cannot inflate " + path);
    return out;
}

RawVolume volume(sparse::Dims dims, ValueType type, std::vector<std::byte> bytes, const std::string& what) {
    const uint64_t want = dims[0] * dims[1] * dims[2] * sparse::bytesOf(type);
    if (bytes.size() != want)
        throw std::runtime_error(what + ": " + std::to_string(bytes.size()) + " bytes, the grid needs " +
                                 std::to_string(want));
    return {dims, type, std::move(bytes)};
}

// NIfTI-1 (the standard's header layout): the voxels start at vox_offset, a
// little-endian float at byte 108; uint8, so no byte order and no scaling
// (scl_slope 1, scl_inter 0 in all three files).
RawVolume nifti(const std::string& path, sparse::Dims dims) {
    std::vector<std::byte> b = gunzip(path);
    float voxOffset = 0;
    std::memcpy(&voxOffset, b.data() + 108, 4);
    b.erase(b.begin(), b.begin() + ptrdiff_t(voxOffset));
    return volume(dims, ValueType::U8, std::move(b), path);
}

// smoke.vdb through OpenVDB's own API: every active voxel of "density",
// offset by the active bounding box's minimum [1, 2, 1] (vdb_print.txt);
// the rest is the background 0.
RawVolume smoke(const std::string& path) {
    openvdb::initialize();
    openvdb::io::File file(path);
    file.open();
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("density"));
    file.close();
    if (!grid) throw std::runtime_error(path + ": no float grid \"density\"");
    const sparse::Dims dims{111, 222, 112};
    std::vector<float> v(dims[0] * dims[1] * dims[2], 0.0f);
    for (auto it = grid->cbeginValueOn(); it; ++it) {
        if (!it.isVoxelValue()) throw std::runtime_error(path + ": an active tile (vdb_print says none)");
        const openvdb::Coord c = it.getCoord() - openvdb::Coord(1, 2, 1);
        v[uint64_t(c.x()) + dims[0] * (uint64_t(c.y()) + dims[1] * uint64_t(c.z()))] = *it;
    }
    std::vector<std::byte> bytes(v.size() * 4);
    std::memcpy(bytes.data(), v.data(), bytes.size());
    return volume(dims, ValueType::F32, std::move(bytes), path);
}

}  // namespace

std::optional<RawVolume> decodeShared(const std::string& relative) {
    const std::string path = sharedData(relative);
    if (path.empty()) return std::nullopt;
    const std::string dir = path.substr(0, path.find_last_of('/') + 1);
    if (relative == "vtk_headsq/quarter.nhdr") {  // int16 LE, one headerless file per slice, quarter.1..93
        std::vector<std::byte> all;
        for (int z = 1; z <= 93; ++z) {
            auto s = fileBytes(dir + "quarter." + std::to_string(z));
            all.insert(all.end(), s.begin(), s.end());
        }
        return volume({64, 64, 93}, ValueType::I16, std::move(all), path);
    }
    if (relative == "vtkjs_lidc2/LIDC2.nhdr")  // uint8, one gzip file
        return volume({256, 256, 133}, ValueType::U8, gunzip(dir + "LIDC2_256x256x133_uint8.raw.gz"), path);
    if (relative == "vtk_headmr/HeadMRVolume.mhd")  // uint8 raw beside the header
        return volume({48, 62, 42}, ValueType::U8, fileBytes(dir + "HeadMRVolume.raw"), path);
    if (relative == "opensci/engine.nii.gz") return nifti(path, {256, 256, 128});
    if (relative == "opensci/fuel.nii.gz") return nifti(path, {64, 33, 32});
    if (relative == "colin27/ch2.nii.gz") return nifti(path, {181, 217, 181});
    if (relative == "cuda_bucky/Bucky_32x32x32_uint8.raw") return volume({32, 32, 32}, ValueType::U8, fileBytes(path), path);
    if (relative == "openvdb_samples/smoke.vdb") return smoke(path);
    throw std::runtime_error("decodeShared: no independent decode of " + relative);
}

}  // namespace svi::test
