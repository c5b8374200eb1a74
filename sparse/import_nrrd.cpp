// NRRD (teem's "nearly raw raster data"): a text header, then the data
// attached (.nrrd) or in files the header names (.nhdr). Only what a scalar
// 3D volume needs is read; fields svi has no use for (kinds, labels, ...)
// are accepted and ignored.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <optional>

#include "sparse/affine.h"
#include "sparse/byte_stream.h"
#include "sparse/errors.h"
#include "sparse/importers.h"

namespace svi::sparse {

namespace {

// A LIST of one file per slice of a large volume can make a long header;
// anything beyond this is not a header.
constexpr size_t kMaxHeaderBytes = 16 << 20;

struct Header {
    std::vector<std::string> lines;  // without line ends
    bool endedAtBlankLine = false;
    uint64_t dataOffset = 0;  // byte after the blank line
};

Header readHeader(const std::string& path) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), std::fclose);
    if (!f) throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
    char magic[8] = {};
    if (std::fread(magic, 1, 8, f.get()) != 8 || std::memcmp(magic, "NRRD000", 7) != 0 ||
        magic[7] < '1' || magic[7] > '9')
        throw InputError(path, "magic", "not a NRRD file: it must start with NRRD0001..NRRD0005");
    std::rewind(f.get());

    Header h;
    std::string line;
    uint64_t offset = 0;
    int c;
    while ((c = std::fgetc(f.get())) != EOF) {
        ++offset;
        if (offset > kMaxHeaderBytes)
            throw InputError(path, "header", "no end of the header within the first 16 MiB");
        if (c != '\n') {
            line += char(c);
            continue;
        }
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) {
            h.endedAtBlankLine = true;
            h.dataOffset = offset;
            return h;
        }
        h.lines.push_back(std::move(line));
        line.clear();
    }
    if (!line.empty()) h.lines.push_back(line);
    h.dataOffset = offset;
    return h;
}

std::optional<ValueType> nrrdType(const std::string& t) {
    static const std::map<std::string, ValueType> kTypes = {
        {"uchar", ValueType::U8},         {"unsigned char", ValueType::U8},
        {"uint8", ValueType::U8},         {"uint8_t", ValueType::U8},
        {"signed char", ValueType::I8},   {"int8", ValueType::I8},
        {"int8_t", ValueType::I8},        {"short", ValueType::I16},
        {"short int", ValueType::I16},    {"signed short", ValueType::I16},
        {"signed short int", ValueType::I16}, {"int16", ValueType::I16},
        {"int16_t", ValueType::I16},      {"ushort", ValueType::U16},
        {"unsigned short", ValueType::U16}, {"unsigned short int", ValueType::U16},
        {"uint16", ValueType::U16},       {"uint16_t", ValueType::U16},
        {"int", ValueType::I32},          {"signed int", ValueType::I32},
        {"int32", ValueType::I32},        {"int32_t", ValueType::I32},
        {"uint", ValueType::U32},         {"unsigned int", ValueType::U32},
        {"uint32", ValueType::U32},       {"uint32_t", ValueType::U32},
        {"float", ValueType::F32},        {"double", ValueType::F64},
    };
    auto it = kTypes.find(t);
    if (it == kTypes.end()) return std::nullopt;
    return it->second;
}

// Field names as teem spells them; lookups ignore case and spaces
// ("byteskip" is an accepted spelling of "byte skip").
std::string fieldKey(std::string_view name) {
    std::string k;
    for (char c : toLower(name))
        if (c != ' ') k += c;
    return k;
}

struct Fields {
    std::map<std::string, std::string> values;  // by fieldKey
    std::vector<std::string> listedFiles;       // after "data file: LIST"
    bool hasList = false;

    const std::string* get(const std::string& key) const {
        auto it = values.find(key);
        return it == values.end() ? nullptr : &it->second;
    }
};

Fields parseFields(const std::string& path, const Header& h) {
    Fields f;
    for (size_t i = 1; i < h.lines.size(); ++i) {
        const std::string& line = h.lines[i];
        if (f.hasList) {
            auto name = trim(line);
            if (!name.empty()) f.listedFiles.emplace_back(name);
            continue;
        }
        if (line.empty() || line[0] == '#') continue;
        if (line.find(":=") != std::string::npos) continue;  // key/value pairs: not ours
        size_t colon = line.find(": ");
        if (colon == std::string::npos)
            throw InputError(path, "header",
                             "line " + std::to_string(i + 1) + " is not 'field: value'");
        std::string key = fieldKey(line.substr(0, colon));
        std::string value(trim(std::string_view(line).substr(colon + 2)));
        if (!f.values.emplace(key, value).second)
            throw InputError(path, line.substr(0, colon), "field given twice");
        if (key == "datafile") {
            auto words = splitWords(value);
            f.hasList = !words.empty() && words[0] == "LIST";
        }
    }
    return f;
}

const std::string& required(const Fields& f, const std::string& path, const std::string& key,
                            const std::string& name) {
    const std::string* v = f.get(key);
    if (!v) throw InputError(path, name, "missing (a NRRD header must give it)");
    return *v;
}

// Which axes of the file are x, y, z: dimension 4 is accepted when one of
// its outer axes has size 1 (a scalar component or a single time step).
struct AxisMap {
    int dimension = 3;
    std::array<int, 3> spatial{0, 1, 2};
};

AxisMap axisMap(const std::string& path, const Fields& f) {
    AxisMap m;
    int64_t d = parseInt(required(f, path, "dimension", "dimension"), path, "dimension");
    auto sizes = splitWords(required(f, path, "sizes", "sizes"));
    if (d == 4 && sizes.size() == 4) {
        m.dimension = 4;
        if (parseInt(sizes[0], path, "sizes") == 1)
            m.spatial = {1, 2, 3};
        else if (parseInt(sizes[3], path, "sizes") != 1)
            throw InputError(path, "sizes",
                             "a 4D volume is read only when its first or last axis has size 1");
        return m;
    }
    if (d != 3 && d != 4)
        throw InputError(path, "dimension",
                         "dimension " + std::to_string(d) + " is not supported (svi reads 3D volumes)");
    if (sizes.size() != size_t(d))
        throw InputError(path, "sizes",
                         "dimension is " + std::to_string(d) + " but " +
                             std::to_string(sizes.size()) + " sizes are given");
    return m;
}

template <typename T>
std::vector<T> perAxis(const std::vector<T>& all, const AxisMap& m) {
    return {all[size_t(m.spatial[0])], all[size_t(m.spatial[1])], all[size_t(m.spatial[2])]};
}

std::vector<std::string_view> axisWords(const std::string& path, const std::string& value,
                                        const AxisMap& m, const std::string& name) {
    auto words = splitWords(value);
    if (words.size() != size_t(m.dimension))
        throw InputError(path, name,
                         "expected " + std::to_string(m.dimension) + " entries, found " +
                             std::to_string(words.size()));
    return words;
}

// "(1,0,0)" -> {1,0,0}; `none` -> empty.
std::vector<double> parseVector(const std::string& path, std::string_view text, const std::string& name) {
    text = trim(text);
    if (text == "none") return {};
    if (text.size() < 2 || text.front() != '(' || text.back() != ')')
        throw InputError(path, name, "expected a vector like (1,0,0), found '" + std::string(text) + "'");
    std::vector<double> v;
    std::string_view inner = text.substr(1, text.size() - 2);
    while (true) {
        size_t comma = inner.find(',');
        v.push_back(parseDouble(inner.substr(0, comma), path, name));
        if (comma == std::string_view::npos) break;
        inner = inner.substr(comma + 1);
    }
    return v;
}

// Space directions separate their vectors by whitespace, which may also
// appear inside a vector: split at the parentheses instead.
std::vector<std::string_view> splitVectors(const std::string& path, std::string_view text,
                                           const std::string& name) {
    std::vector<std::string_view> parts;
    size_t i = 0;
    while (true) {
        while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
        if (i >= text.size()) break;
        size_t end;
        if (text[i] == '(') {
            end = text.find(')', i);
            if (end == std::string_view::npos) throw InputError(path, name, "unclosed '('");
            ++end;
        } else {
            end = i;
            while (end < text.size() && !std::isspace(static_cast<unsigned char>(text[end]))) ++end;
        }
        parts.push_back(text.substr(i, end - i));
        i = end;
    }
    return parts;
}

// How a `space` converts to svi's world frame (RAS+, NIfTI's): the sign of
// each world coordinate, and the frame's name. Spaces without anatomical
// meaning (scanner-xyz, 3D-right-handed, 3D-left-handed) are taken as given.
struct SpaceFrame {
    Vec3d sign{1, 1, 1};
    const char* frame = "as stored";
};

SpaceFrame spaceFrame(const std::string& path, const std::string& text) {
    std::string s = toLower(std::string(trim(text)));
    if (s.ends_with("-time")) s.resize(s.size() - 5);
    if (s == "right-anterior-superior" || s == "ras") return {{1, 1, 1}, "RAS"};
    if (s == "left-anterior-superior" || s == "las") return {{-1, 1, 1}, "RAS"};
    if (s == "left-posterior-superior" || s == "lps") return {{-1, -1, 1}, "RAS"};
    if (s == "scanner-xyz" || s == "3d-right-handed" || s == "3d-left-handed") return {};
    throw InputError(path, "space",
                     "unknown space '" + std::string(trim(text)) +
                         "' (svi reads right-anterior-superior, left-anterior-superior, left-posterior-superior "
                         "(each also with -time), their abbreviations RAS, LAS, LPS, scanner-xyz, "
                         "3D-right-handed, 3D-left-handed)");
}

void readGeometry(const std::string& path, const Fields& f, const AxisMap& m, VolumeInfo& info) {
    SpaceFrame frame;
    if (const std::string* sp = f.get("space")) frame = spaceFrame(path, *sp);
    info.worldFrame = frame.frame;
    if (const std::string* dirs = f.get("spacedirections")) {
        auto parts = splitVectors(path, *dirs, "space directions");
        if (parts.size() != size_t(m.dimension))
            throw InputError(path, "space directions",
                             "expected " + std::to_string(m.dimension) + " entries, found " +
                                 std::to_string(parts.size()));
        // Each spatial axis's vector is the world step of one voxel along it:
        // its length is the spacing, its direction (signs and rotation kept)
        // the axis, both after converting the space to RAS.
        std::array<Vec3d, 3> columns{};
        for (int a = 0; a < 3; ++a) {
            auto v = parseVector(path, parts[size_t(m.spatial[size_t(a)])], "space directions");
            if (v.empty()) throw InputError(path, "space directions", "a spatial axis has direction 'none'");
            if (v.size() != 3)
                throw InputError(path, "space directions",
                                 "expected 3-vectors (a 3D space), found one with " + std::to_string(v.size()) +
                                     " components");
            for (size_t r = 0; r < 3; ++r) columns[size_t(a)][r] = v[r] * frame.sign[r];
        }
        setAxesFromColumns(columns, info, path, "space directions");
    } else if (const std::string* sp = f.get("spacings")) {
        auto words = perAxis(axisWords(path, *sp, m, "spacings"), m);
        for (size_t a = 0; a < 3; ++a) info.spacing[a] = parseDouble(words[a], path, "spacings");
    }
    for (size_t a = 0; a < 3; ++a)
        if (!std::isfinite(info.spacing[a]) || info.spacing[a] <= 0)
            throw InputError(path, f.get("spacedirections") ? "space directions" : "spacings",
                             "spacing must be finite and positive, got " +
                                 numberText(info.spacing[a]));
    if (const std::string* o = f.get("spaceorigin")) {
        auto v = parseVector(path, *o, "space origin");
        if (v.size() != 3) throw InputError(path, "space origin", "expected a 3-vector");
        for (size_t a = 0; a < 3; ++a) {
            if (!std::isfinite(v[a])) throw InputError(path, "space origin", "is not finite");
            info.origin[a] = v[a] * frame.sign[a] + 0.0;  // + 0.0: no -0
        }
    }
}

// Where the data of one file starts once `lines` text lines are skipped.
uint64_t skipLines(const std::string& file, uint64_t start, uint64_t lines) {
    if (lines == 0) return start;
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(file.c_str(), "rb"), std::fclose);
    if (!f || fseeko(f.get(), off_t(start), SEEK_SET) != 0)
        throw InputError(file, "line skip", "cannot open the data file");
    uint64_t offset = start, seen = 0;
    int c;
    while (seen < lines && (c = std::fgetc(f.get())) != EOF) {
        ++offset;
        if (c == '\n') ++seen;
    }
    if (seen < lines)
        throw InputError(file, "line skip",
                         "the data file has " + std::to_string(seen) + " lines, " +
                             std::to_string(lines) + " should be skipped");
    return offset;
}

struct DataLayout {
    std::vector<std::string> files;  // empty: data attached after the header
    uint64_t bytesPerFile = 0;
};

DataLayout dataFiles(const std::string& path, const Fields& f, const AxisMap& m,
                     const std::vector<uint64_t>& sizes, uint64_t totalBytes) {
    DataLayout layout;
    const std::string* df = f.get("datafile");
    if (!df) {
        layout.bytesPerFile = totalBytes;
        return layout;
    }
    auto words = splitWords(*df);
    const bool pattern = !f.hasList && (words.size() == 4 || words.size() == 5) &&
                         words[0].find('%') != std::string_view::npos;

    // Each file holds the first `subdim` axes: by default (as in teem) one
    // file per position of the slowest axis for LIST and patterns, the whole
    // volume for a single file.
    int64_t sd = (f.hasList || pattern) ? m.dimension - 1 : m.dimension;
    if (f.hasList && words.size() > 2) throw InputError(path, "data file", "expected 'LIST [subdim]'");
    if (f.hasList && words.size() == 2) sd = parseInt(words[1], path, "data file");
    if (pattern && words.size() == 5) sd = parseInt(words[4], path, "data file");
    if (sd < 1 || sd > m.dimension)
        throw InputError(path, "data file",
                         "subdim " + std::to_string(sd) + " must be between 1 and the dimension");
    uint64_t filesNeeded = 1;
    for (size_t a = size_t(sd); a < sizes.size(); ++a) filesNeeded *= sizes[a];

    if (f.hasList) {
        for (auto& name : f.listedFiles) layout.files.push_back(resolveBeside(path, name));
        if (layout.files.empty()) throw InputError(path, "data file", "LIST names no files");
    } else if (pattern) {
        int64_t first = parseInt(words[1], path, "data file");
        int64_t last = parseInt(words[2], path, "data file");
        int64_t step = parseInt(words[3], path, "data file");
        for (auto& name : expandFilePattern(words[0], first, last, step, filesNeeded, path, "data file"))
            layout.files.push_back(resolveBeside(path, name));
    } else {
        if (df->empty()) throw InputError(path, "data file", "no file named");
        layout.files.push_back(resolveBeside(path, *df));
    }
    if (layout.files.size() != filesNeeded)
        throw InputError(path, "data file",
                         std::to_string(layout.files.size()) + " data files named, the sizes need " +
                             std::to_string(filesNeeded));
    layout.bytesPerFile = totalBytes / filesNeeded;
    return layout;
}

}  // namespace

std::unique_ptr<SlabSource> openNrrd(const std::string& path, const ImportOptions& opts) {
    Header h = readHeader(path);
    Fields f = parseFields(path, h);
    AxisMap m = axisMap(path, f);

    VolumeInfo info;
    info.sourcePath = path;
    info.sourceFormat = "nrrd";

    const std::string& typeName = required(f, path, "type", "type");
    auto type = nrrdType(typeName);
    if (!type)
        throw InputError(path, "type",
                         "unsupported type '" + typeName +
                             "' (svi reads 8-, 16- and 32-bit integers, float and double)");
    info.type = *type;

    auto sizeWords = axisWords(path, required(f, path, "sizes", "sizes"), m, "sizes");
    std::vector<uint64_t> sizes;
    for (auto w : sizeWords) {
        int64_t s = parseInt(w, path, "sizes");
        if (s <= 0) throw InputError(path, "sizes", "sizes must be positive, got " + std::to_string(s));
        sizes.push_back(uint64_t(s));
    }
    info.dims = parseDims(perAxis(sizeWords, m), path, "sizes");
    const uint64_t totalBytes = checkedVolumeBytes(info.dims, info.type, path, "sizes");

    std::string encoding = toLower(required(f, path, "encoding", "encoding"));
    bool gzip = encoding == "gzip" || encoding == "gz";
    if (!gzip && encoding != "raw")
        throw InputError(path, "encoding",
                         "unsupported encoding '" + encoding + "' (svi reads raw and gzip)");

    bool bigEndian = false;
    if (bytesOf(info.type) > 1) {
        std::string endian = toLower(required(f, path, "endian", "endian"));
        if (endian != "little" && endian != "big")
            throw InputError(path, "endian", "must be 'little' or 'big', found '" + endian + "'");
        bigEndian = endian == "big";
    }

    int64_t byteSkip = 0, lineSkip = 0;
    if (auto* v = f.get("byteskip")) byteSkip = parseInt(*v, path, "byte skip");
    if (byteSkip < -1) throw InputError(path, "byte skip", "must be -1 or more");
    if (byteSkip == -1 && gzip)
        throw InputError(path, "byte skip", "-1 (data at the end of the file) needs raw encoding");
    if (auto* v = f.get("lineskip")) lineSkip = parseInt(*v, path, "line skip");
    if (lineSkip < 0) throw InputError(path, "line skip", "must not be negative");

    readGeometry(path, f, m, info);
    DataLayout layout = dataFiles(path, f, m, sizes, totalBytes);
    if (layout.files.empty() && !h.endedAtBlankLine)
        throw InputError(path, "header",
                         "the header has no end: no blank line before the data and no 'data file'");
    finishInfo(info, opts, path, "spacings");

    // Build one stream per file, checking every plain file's size now so a
    // wrong header fails before any voxel is converted.
    const bool attached = layout.files.empty();
    const std::vector<std::string> files = attached ? std::vector<std::string>{path} : layout.files;
    const std::string field = attached ? "sizes" : "data file";
    std::vector<StreamFactory> parts;
    for (const std::string& file : files) {
        const uint64_t size = fileSizeOf(file, field, attached ? std::string() : path);
        uint64_t start = skipLines(file, attached ? h.dataOffset : 0, uint64_t(lineSkip));
        StreamSpec spec{file, field, start, 0, layout.bytesPerFile, {}, attached ? std::string() : path};
        if (gzip) {
            spec.skipBefore = uint64_t(byteSkip);  // teem skips inflated bytes
            parts.push_back([spec] { return openInflateStream(spec); });
            continue;
        }
        if (byteSkip == -1) {
            if (size < start + layout.bytesPerFile)
                throw InputError(file, field,
                                 "data file is smaller than dims x type: expected " +
                                     std::to_string(layout.bytesPerFile) + " bytes, found " +
                                     std::to_string(size > start ? size - start : 0));
            spec.offset = size - layout.bytesPerFile;
        } else {
            spec.offset = start + uint64_t(byteSkip);
        }
        openPlainStream(spec);  // checks the size now; reopened when its turn comes
        parts.push_back([spec] { return openPlainStream(spec); });
    }

    SampleConversion conv;
    conv.stored = info.type;
    conv.swapBytes = bigEndian != hostIsBigEndian();
    auto stream = parts.size() == 1 ? parts[0]() : concatStreams(std::move(parts));
    return streamSource(std::move(info), std::move(stream), conv);
}

}  // namespace svi::sparse
