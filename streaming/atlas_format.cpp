#include "streaming/atlas_format.h"

#include <algorithm>
#include <cmath>

namespace svi::streaming {

uint32_t AtlasEncoding::encode(double v) const {
    double q = std::round((v - offset) / scale);
    if (!(q >= 0)) return 0;  // also NaN
    return uint32_t(std::min(q, double(maxCode())));
}

AtlasEncoding chooseEncoding(const sparse::StoreInfo& info) {
    using sparse::ValueType;
    switch (info.type) {
    case ValueType::U8: return {AtlasFormat::U8, 0, 1};
    case ValueType::I8: return {AtlasFormat::U8, -128, 1};
    case ValueType::U16: return {AtlasFormat::U16, 0, 1};
    case ValueType::I16: return {AtlasFormat::U16, -32768, 1};
    default: break;
    }
    double lo = std::min(info.valueRange[0], info.background);
    double hi = std::max(info.valueRange[1], info.background);
    double range = hi - lo;
    if (!(range > 0)) range = 1;  // constant volume: every voxel encodes as 0
    return {AtlasFormat::U16, lo, range / 65535.0};
}

}  // namespace svi::streaming
