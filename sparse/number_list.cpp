#include "sparse/number_list.h"

#include <charconv>
#include <cmath>

#include "sparse/errors.h"

namespace svi::sparse {

namespace {
std::string_view trimSpaces(std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
    return s;
}
std::string quote(std::string_view s) { return "'" + std::string(s) + "'"; }
}  // namespace

double parseNumber(std::string_view text, const std::string& field, std::string_view whole) {
    // A number on its own is quoted once; one inside a larger argument after that argument.
    const std::string shown = whole.empty() || whole == text ? "" : quote(whole) + ": ";
    std::string_view t = trimSpaces(text);
    if (t.empty()) throw InputError("", field, shown + "a number is missing");
    if (t.size() > 1 && t.front() == '+' && t[1] != '-' && t[1] != '+') t.remove_prefix(1);
    double v = 0;
    // from_chars: the C locale, no hex without asking, and `end` says where the number stopped.
    const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec == std::errc::result_out_of_range)
        throw InputError("", field, shown + quote(t) + " is out of range");
    if (ec != std::errc() || end != t.data() + t.size())
        throw InputError("", field, shown + quote(t) + " is not a number");
    if (!std::isfinite(v)) throw InputError("", field, shown + quote(t) + " is not a finite number");
    return v;
}

std::vector<double> parseNumberList(std::string_view text, size_t count, const std::string& field,
                                    std::string_view names, std::string_view whole) {
    if (whole.empty()) whole = text;
    std::vector<std::string_view> parts;
    for (size_t start = 0;;) {
        const size_t comma = text.find(',', start);
        parts.push_back(text.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
        if (comma == std::string_view::npos) break;
        start = comma + 1;
    }
    if (parts.size() != count) {
        std::string expected = "expected " + std::to_string(count) + " comma-separated number" + (count == 1 ? "" : "s");
        if (!names.empty()) expected += " (" + std::string(names) + ")";
        throw InputError("", field, quote(whole) + ": " + expected + ", got " + std::to_string(parts.size()) + " part" +
                                        (parts.size() == 1 ? "" : "s"));
    }
    std::vector<double> out;
    out.reserve(count);
    for (size_t i = 0; i < parts.size(); ++i) {
        if (trimSpaces(parts[i]).empty())
            throw InputError("", field, quote(whole) + ": number " + std::to_string(i + 1) + " is empty");
        out.push_back(parseNumber(parts[i], field, whole));
    }
    return out;
}

}  // namespace svi::sparse
