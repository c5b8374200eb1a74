// Basic vocabulary of the sparse layer: voxel value types, volume geometry.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace svi::sparse {

/// Voxel types a source may have. The store keeps the source's type: a u8
/// volume is decoded into 1-byte voxels wherever the store is read.
enum class ValueType : uint8_t { U8, I8, U16, I16, U32, I32, F32, F64 };

constexpr size_t bytesOf(ValueType t) {
    switch (t) {
    case ValueType::U8: case ValueType::I8: return 1;
    case ValueType::U16: case ValueType::I16: return 2;
    case ValueType::U32: case ValueType::I32: case ValueType::F32: return 4;
    case ValueType::F64: return 8;
    }
    return 0;
}
constexpr bool isFloat(ValueType t) { return t == ValueType::F32 || t == ValueType::F64; }

std::string_view nameOf(ValueType t);                       // "u8", "i16", "f32", ...
std::optional<ValueType> parseValueType(std::string_view);  // inverse of nameOf
std::string valueTypeNames();                               // "u8, i8, ..." for messages

using Dims = std::array<uint64_t, 3>;
using Vec3d = std::array<double, 3>;

inline uint64_t voxelCount(const Dims& d) { return d[0] * d[1] * d[2]; }

/// Calls f with a value of `type`'s C++ type (the one switch over the voxel
/// types: code generic in the type takes `decltype(tag)`).
template <class F>
decltype(auto) withValueType(ValueType type, F&& f) {
    switch (type) {
    case ValueType::U8: return f(uint8_t{});
    case ValueType::I8: return f(int8_t{});
    case ValueType::U16: return f(uint16_t{});
    case ValueType::I16: return f(int16_t{});
    case ValueType::U32: return f(uint32_t{});
    case ValueType::I32: return f(int32_t{});
    case ValueType::F32: return f(float{});
    case ValueType::F64: return f(double{});
    }
    return f(uint8_t{});  // unreachable: parseValueType admits only the cases above
}

/// Voxel `index` of a buffer of native-type voxels, as a double (exact for
/// every type but the largest 64-bit magnitudes, which no type here has).
double valueAt(ValueType type, const std::byte* voxels, size_t index);

/// What an importer knows about its source before reading any voxel.
struct VolumeInfo {
    Dims dims{0, 0, 0};              // voxels along x, y, z
    ValueType type = ValueType::U8;  // type of the values the source yields
    Vec3d spacing{1, 1, 1};          // world size of a voxel along x, y, z
    Vec3d origin{0, 0, 0};           // world position of the centre of voxel (0,0,0)
    // Voxel (i,j,k) sits at origin + sum_a axes[a] * spacing[a] * idx[a]
    // (ITK's convention: spacing positive, flips and rotations in the axes).
    std::array<Vec3d, 3> axes{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};  // axes[a]: unit world direction of index axis a
    // The frame world coordinates are in: "RAS" (x right, y anterior, z
    // superior: NIfTI's, and where svi converts NRRD's and MetaImage's LPS)
    // or "as stored" (no anatomical meaning known: taken as given).
    std::string worldFrame = "as stored";
    std::string sourcePath;          // as given by the user
    std::string sourceFormat;        // "raw", "nrrd", "metaimage", "nifti", "vdb", "generated"
};

/// Checks dims, spacing, origin and axes (sparse/affine.h: checkAxes) of an importer's result; throws InputError naming
/// `file` and the field. Every importer calls it before reading voxels, so no
/// allocation is ever sized by an unchecked header field.
void validate(const VolumeInfo& info, const std::string& file);

/// Parses "512M", "4G", "1024", "1.5G" (binary units). Throws InputError on bad text.
uint64_t parseByteSize(std::string_view text, const std::string& what);
std::string formatBytes(uint64_t bytes);  // "1.5 GiB"

}  // namespace svi::sparse
