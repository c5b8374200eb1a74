// The one parser of numbers given as text on the command line: a single
// number, or a list of exactly N comma-separated numbers ("1,2,3"). Every part
// must be a whole finite number (no trailing characters, no NaN or inf, no
// empty part); spaces around a part and one leading '+' are allowed. Errors
// are InputErrors naming the field (e.g. "--material") and the text.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace svi::sparse {

/// The largest magnitude a world coordinate given as text may have (eye,
/// target, point lights, orthographic height). The shader works in 32-bit
/// floats (largest 3.4e38); up to 1e18 squared distances (1e36) stay finite there.
inline constexpr double kMaxWorldCoordinate = 1e18;
inline constexpr const char* kMaxWorldCoordinateText = "1e18 in magnitude";

/// One finite number; `whole` is the text quoted in the message (default: `text`).
double parseNumber(std::string_view text, const std::string& field, std::string_view whole = {});

/// Exactly `count` comma-separated finite numbers. `names` (e.g. "ka,kd,ks,shininess")
/// is shown in the message when the count is wrong; `whole` is the text quoted
/// in messages when the list is part of a larger argument ("dir:1,2").
std::vector<double> parseNumberList(std::string_view text, size_t count, const std::string& field,
                                    std::string_view names = {}, std::string_view whole = {});

template <size_t N>
std::array<double, N> parseNumbers(std::string_view text, const std::string& field, std::string_view names = {},
                                   std::string_view whole = {}) {
    const auto v = parseNumberList(text, N, field, names, whole);
    std::array<double, N> out{};
    for (size_t i = 0; i < N; ++i) out[i] = v[i];
    return out;
}

}  // namespace svi::sparse
