// How store voxels are held in the device atlas.
//
// Decision (docs/rendering.md): two formats, both integer, so trilinear
// interpolation happens on exact integers and a u8 store stays 1 byte/voxel.
//   U8:  u8 and i8 stores, exact: q = v - typeMin, data = typeMin + q.
//   U16: every other type. u16/i16 stores exact (q = v - typeMin); u32, i32,
//        f32 and f64 normalised over the store's value range:
//        q = round((v - min) / (max - min) * 65535), data = min + q * (max - min) / 65535,
//        i.e. 1/65535 of the range as quantisation step.
// Words: U8 packs 4 voxels per uint (voxel i in byte i % 4), U16 2 per uint.
#pragma once

#include <cstdint>

#include "sparse/store.h"

namespace svi::streaming {

enum class AtlasFormat : uint32_t { U8 = 0, U16 = 1 };

struct AtlasEncoding {
    AtlasFormat format = AtlasFormat::U8;
    double offset = 0;  // data = offset + scale * q
    double scale = 1;

    uint32_t bytesPerVoxel() const { return format == AtlasFormat::U8 ? 1 : 2; }
    uint32_t maxCode() const { return format == AtlasFormat::U8 ? 255u : 65535u; }
    /// Atlas code of a data value (rounded, clamped to the code range).
    uint32_t encode(double v) const;
    double decode(uint32_t q) const { return offset + scale * q; }
};

AtlasEncoding chooseEncoding(const sparse::StoreInfo&);

}  // namespace svi::streaming
