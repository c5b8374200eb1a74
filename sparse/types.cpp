#include "sparse/types.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include "sparse/affine.h"
#include "sparse/errors.h"

namespace svi::sparse {

namespace {
constexpr std::string_view kTypeNames[] = {"u8", "i8", "u16", "i16", "u32", "i32", "f32", "f64"};
// No volume we accept may need more than this many bytes: a guard against
// headers whose dims multiply to something no file can hold (2^50 = 1 PiB).
constexpr uint64_t kMaxVolumeBytes = uint64_t(1) << 50;
}  // namespace

std::string_view nameOf(ValueType t) { return kTypeNames[static_cast<int>(t)]; }

std::optional<ValueType> parseValueType(std::string_view s) {
    for (int i = 0; i < 8; ++i)
        if (kTypeNames[i] == s) return static_cast<ValueType>(i);
    return std::nullopt;
}

std::string valueTypeNames() {
    std::string s;
    for (auto n : kTypeNames) s += (s.empty() ? "" : ", ") + std::string(n);
    return s;
}

double valueAt(ValueType type, const std::byte* voxels, size_t index) {
    return withValueType(type, [&](auto tag) {
        decltype(tag) v;
        std::memcpy(&v, voxels + index * sizeof(v), sizeof(v));
        return double(v);
    });
}

void validate(const VolumeInfo& info, const std::string& file) {
    uint64_t bytes = bytesOf(info.type);
    for (int a = 0; a < 3; ++a) {
        if (info.dims[a] == 0)
            throw InputError(file, "dims", "dimension " + std::to_string(a) + " is zero");
        if (info.dims[a] > kMaxVolumeBytes || bytes > kMaxVolumeBytes / info.dims[a])
            throw InputError(file, "dims", "dimensions are too large (overflow)");
        bytes *= info.dims[a];
    }
    for (int a = 0; a < 3; ++a) {
        double s = info.spacing[a];
        if (!std::isfinite(s) || s <= 0)
            throw InputError(file, "spacing", "spacing along axis " + std::to_string(a) +
                                                  " must be finite and positive, got " + std::to_string(s));
        if (!std::isfinite(info.origin[a]))
            throw InputError(file, "origin", "origin must be finite");
    }
    checkAxes(info.axes, file, "axes");
}

uint64_t parseByteSize(std::string_view text, const std::string& what) {
    const std::string s(text);
    // from_chars, not strtod: no hex ("0x20M"), no leading spaces, no "infinity".
    double v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end == s.data())
        throw InputError("", what, "cannot read size '" + s + "' (use e.g. 512M, 4G)");
    const std::string suffix(end, s.data() + s.size());
    double mult = 1;
    if (suffix == "" || suffix == "B") mult = 1;
    else if (suffix == "K" || suffix == "KiB" || suffix == "k") mult = 1024.0;
    else if (suffix == "M" || suffix == "MiB") mult = 1024.0 * 1024;
    else if (suffix == "G" || suffix == "GiB") mult = 1024.0 * 1024 * 1024;
    else if (suffix == "T" || suffix == "TiB") mult = 1024.0 * 1024 * 1024 * 1024;
    else throw InputError("", what, "cannot read size '" + s + "' (use e.g. 512M, 4G)");
    // At least one byte: a fraction that rounds to 0 would read as "no limit".
    if (!std::isfinite(v) || v * mult < 1 || v * mult > 1e18)
        throw InputError("", what, "size '" + s + "' must be at least 1 byte and at most 1e18, with an optional K/M/G/T suffix");
    return uint64_t(v * mult);
}

std::string formatBytes(uint64_t b) {
    const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
    double v = double(b);
    int u = 0;
    while (v >= 1024 && u < 4) { v /= 1024; ++u; }
    char buf[32];
    std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.1f %s", v, units[u]);
    return buf;
}

}  // namespace svi::sparse
