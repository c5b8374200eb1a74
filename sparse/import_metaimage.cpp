// MetaImage (ITK's MetaIO): a "Key = Value" text header ending with
// ElementDataFile, the data in the named file (.mhd) or right after the
// header (.mha, ElementDataFile = LOCAL), optionally zlib-compressed.
#include <cmath>
#include <cstdio>
#include <algorithm>
#include <cstring>
#include <map>
#include <optional>

#include "sparse/affine.h"
#include "sparse/byte_stream.h"
#include "sparse/errors.h"
#include "sparse/importers.h"

namespace svi::sparse {

namespace {

constexpr size_t kMaxHeaderBytes = 16 << 20;
constexpr size_t kMaxLineBytes = 64 << 10;

struct Header {
    std::map<std::string, std::string> values;  // by lower-case key
    std::vector<std::string> listedFiles;       // after ElementDataFile = LIST
    uint64_t dataOffset = 0;                    // byte after the ElementDataFile line

    const std::string* get(const std::string& key) const {
        auto it = values.find(toLower(key));
        return it == values.end() ? nullptr : &it->second;
    }
};

// Reads lines up to and including ElementDataFile (and, for LIST, the file
// names after it). Binary or endless input stops at the first line that
// cannot be a header line or at kMaxHeaderBytes.
Header readHeader(const std::string& path) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), std::fclose);
    if (!f) throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
    Header h;
    std::string line;
    uint64_t offset = 0;
    size_t lineNo = 0;
    bool inList = false;
    auto takeLine = [&](std::string& text) -> bool {  // true: header complete
        ++lineNo;
        if (!text.empty() && text.back() == '\r') text.pop_back();
        if (inList) {
            auto name = trim(text);
            if (!name.empty()) h.listedFiles.emplace_back(name);
            return false;
        }
        if (trim(text).empty() || trim(text)[0] == '%' || trim(text)[0] == '#') return false;
        size_t eq = text.find('=');
        if (eq == std::string::npos)
            throw InputError(path, "header",
                             "line " + std::to_string(lineNo) + " is not 'Key = Value' (not a MetaImage header?)");
        std::string key = toLower(trim(std::string_view(text).substr(0, eq)));
        std::string value(trim(std::string_view(text).substr(eq + 1)));
        if (!h.values.emplace(key, value).second)
            throw InputError(path, std::string(trim(std::string_view(text).substr(0, eq))), "given twice");
        if (key != "elementdatafile") return false;
        h.dataOffset = offset;
        auto words = splitWords(value);
        inList = !words.empty() && words[0] == "LIST";
        return !inList;
    };
    int c;
    while ((c = std::fgetc(f.get())) != EOF) {
        if (++offset > kMaxHeaderBytes)
            throw InputError(path, "ElementDataFile", "no ElementDataFile within the first 16 MiB");
        if (c == '\0' || line.size() > kMaxLineBytes)
            throw InputError(path, "header", "binary data where a MetaImage header line should be");
        if (c != '\n') {
            line += char(c);
            continue;
        }
        if (takeLine(line)) return h;
        line.clear();
    }
    if (!line.empty() && takeLine(line)) {
        h.dataOffset = offset;
        return h;
    }
    if (!h.get("ElementDataFile"))
        throw InputError(path, "ElementDataFile", "missing: the header must end with ElementDataFile");
    return h;  // a LIST runs to the end of the file
}

std::optional<ValueType> metaType(const std::string& t) {
    static const std::map<std::string, ValueType> kTypes = {
        {"MET_UCHAR", ValueType::U8},  {"MET_CHAR", ValueType::I8},
        {"MET_USHORT", ValueType::U16}, {"MET_SHORT", ValueType::I16},
        {"MET_UINT", ValueType::U32},  {"MET_INT", ValueType::I32},
        {"MET_FLOAT", ValueType::F32}, {"MET_DOUBLE", ValueType::F64},
    };
    auto it = kTypes.find(t);
    if (it == kTypes.end()) return std::nullopt;
    return it->second;
}

bool parseBool(const std::string& path, const std::string& name, const std::string& value) {
    std::string v = toLower(value);
    if (v == "true" || v == "1") return true;
    if (v == "false" || v == "0") return false;
    throw InputError(path, name, "expected True or False, found '" + value + "'");
}

Vec3d parseVec3(const std::string& path, const std::string& name, const std::string& value) {
    auto words = splitWords(value);
    if (words.size() != 3)
        throw InputError(path, name, "expected 3 values (NDims), found " + std::to_string(words.size()));
    Vec3d v;
    for (size_t a = 0; a < 3; ++a) v[a] = parseDouble(words[a], path, name);
    return v;
}

const std::string& required(const Header& h, const std::string& path, const std::string& name) {
    const std::string* v = h.get(name);
    if (!v) throw InputError(path, name, "missing (a MetaImage header must give it)");
    return *v;
}

// MetaImage's world is ITK's, LPS+ (x towards the patient's left, y
// posterior, z superior), whatever AnatomicalOrientation says: ITK's reader
// takes the direction from TransformMatrix (alias Orientation, Rotation)
// alone, nine numbers listing index axis 0's world direction first, then
// axis 1's, then axis 2's. svi's world is RAS+, so x and y change sign, of
// the origin and of every axis.
void readOrientation(const std::string& path, const Header& h, VolumeInfo& info) {
    std::array<Vec3d, 3> columns{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    std::string field = "TransformMatrix";
    for (const char* name : {"TransformMatrix", "Orientation", "Rotation"})
        if (auto* t = h.get(name)) {
            field = name;
            auto words = splitWords(*t);
            if (words.size() != 9)
                throw InputError(path, name, "expected 9 numbers (3 x 3), found " + std::to_string(words.size()));
            for (size_t i = 0; i < 9; ++i) columns[i / 3][i % 3] = parseDouble(words[i], path, name);
            break;
        }
    // Informational in ITK (the reader does not place voxels by it); checked
    // so that a damaged header is not silently half-read.
    if (auto* o = h.get("AnatomicalOrientation")) {
        std::string code = toLower(std::string(trim(*o)));
        bool ok = code.size() == 3;
        int seen = 0;
        for (char c : code) {
            const int pair = c == 'r' || c == 'l' ? 1 : c == 'a' || c == 'p' ? 2 : c == 's' || c == 'i' ? 4 : c == '?' ? 0 : -1;
            if (pair < 0 || (pair & seen)) ok = false;
            if (pair > 0) seen |= pair;
        }
        if (!ok)
            throw InputError(path, "AnatomicalOrientation",
                             "'" + *o + "' is not three letters, one each of R/L, A/P, S/I (or ?)");
    }
    for (auto& c : columns) c[0] = -c[0], c[1] = -c[1];
    info.origin[0] = -info.origin[0] + 0.0;  // + 0.0: no -0 in svi info
    info.origin[1] = -info.origin[1] + 0.0;
    const Vec3d spacing = info.spacing;
    setAxesFromColumns(columns, info, path, field);
    // The matrix holds directions; their lengths (1 in any sane file) are
    // not spacing. ElementSpacing stays the spacing.
    info.spacing = spacing;
    info.worldFrame = "RAS";
}

// The geometry and element fields, checked before anything is sized by them.
VolumeInfo readInfo(const std::string& path, const Header& h) {
    VolumeInfo info;
    info.sourcePath = path;
    info.sourceFormat = "metaimage";
    if (auto* t = h.get("ObjectType"); t && toLower(*t) != "image")
        throw InputError(path, "ObjectType", "'" + *t + "' is not an Image");
    int64_t ndims = parseInt(required(h, path, "NDims"), path, "NDims");
    if (ndims != 3)
        throw InputError(path, "NDims",
                         "NDims " + std::to_string(ndims) + " is not supported (svi reads 3D volumes)");
    info.dims = parseDims(splitWords(required(h, path, "DimSize")), path, "DimSize");

    const std::string& typeName = required(h, path, "ElementType");
    auto type = metaType(typeName);
    if (!type)
        throw InputError(path, "ElementType",
                         "unsupported ElementType '" + typeName +
                             "' (svi reads MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_UINT, "
                             "MET_INT, MET_FLOAT, MET_DOUBLE)");
    info.type = *type;
    if (auto* ch = h.get("ElementNumberOfChannels");
        ch && parseInt(*ch, path, "ElementNumberOfChannels") != 1)
        throw InputError(path, "ElementNumberOfChannels", "svi reads one channel, found " + *ch);
    checkedVolumeBytes(info.dims, info.type, path, "DimSize");

    // ElementSpacing is the sample distance; ElementSize (the extent of a
    // voxel) stands in for it only when absent, as MetaIO does.
    std::string spacingField = h.get("ElementSpacing") ? "ElementSpacing" : "ElementSize";
    if (auto* s = h.get(spacingField)) info.spacing = parseVec3(path, spacingField, *s);
    for (double s : info.spacing)
        if (!std::isfinite(s) || s <= 0)
            throw InputError(path, spacingField,
                             "spacing must be finite and positive, got " + numberText(s));
    for (const char* name : {"Offset", "Position", "Origin"})
        if (auto* o = h.get(name)) {
            info.origin = parseVec3(path, name, *o);
            for (double v : info.origin)
                if (!std::isfinite(v)) throw InputError(path, name, "is not finite");
            break;
        }
    readOrientation(path, h, info);
    return info;
}

bool bigEndianData(const std::string& path, const Header& h) {
    for (const char* name : {"BinaryDataByteOrderMSB", "ElementByteOrderMSB"})
        if (auto* v = h.get(name)) return parseBool(path, name, *v);
    return false;
}

std::vector<std::string> dataFiles(const std::string& path, const Header& h, uint64_t slices) {
    const std::string& value = required(h, path, "ElementDataFile");
    auto words = splitWords(value);
    std::vector<std::string> files;
    if (!words.empty() && words[0] == "LIST") {
        for (auto& name : h.listedFiles) files.push_back(resolveBeside(path, name));
        if (files.empty()) throw InputError(path, "ElementDataFile", "LIST names no files");
    } else if (words.size() == 4 && words[0].find('%') != std::string_view::npos) {
        int64_t first = parseInt(words[1], path, "ElementDataFile");
        int64_t last = parseInt(words[2], path, "ElementDataFile");
        int64_t step = parseInt(words[3], path, "ElementDataFile");
        for (auto& name : expandFilePattern(words[0], first, last, step, slices, path, "ElementDataFile"))
            files.push_back(resolveBeside(path, name));
    } else {
        if (value.empty()) throw InputError(path, "ElementDataFile", "no file named");
        files.push_back(resolveBeside(path, value));
    }
    // Each file holds the same number of whole slices (one each, usually).
    if (files.size() > slices || slices % files.size() != 0)
        throw InputError(path, "ElementDataFile",
                         std::to_string(files.size()) + " data files cannot hold " +
                             std::to_string(slices) + " slices equally");
    return files;
}

}  // namespace

std::unique_ptr<SlabSource> openMetaImage(const std::string& path, const ImportOptions& opts) {
    Header h = readHeader(path);
    VolumeInfo info = readInfo(path, h);
    const uint64_t totalBytes = checkedVolumeBytes(info.dims, info.type, path, "DimSize");

    if (auto* b = h.get("BinaryData"); b && !parseBool(path, "BinaryData", *b))
        throw InputError(path, "BinaryData", "ASCII (BinaryData = False) data is not supported");
    bool compressed = false;
    if (auto* c = h.get("CompressedData")) compressed = parseBool(path, "CompressedData", *c);
    uint64_t compressedSize = 0;
    if (auto* c = h.get("CompressedDataSize")) {
        int64_t v = parseInt(*c, path, "CompressedDataSize");
        if (v <= 0) throw InputError(path, "CompressedDataSize", "must be positive");
        compressedSize = uint64_t(v);
    }
    int64_t headerSize = 0;
    if (auto* v = h.get("HeaderSize")) headerSize = parseInt(*v, path, "HeaderSize");
    if (headerSize < -1) throw InputError(path, "HeaderSize", "must be -1 or more");
    if (headerSize == -1 && compressed)
        throw InputError(path, "HeaderSize", "-1 (data at the end of the file) needs uncompressed data");

    const bool local = toLower(required(h, path, "ElementDataFile")) == "local";
    std::vector<std::string> files =
        local ? std::vector<std::string>{path} : dataFiles(path, h, info.dims[2]);
    if (compressedSize && files.size() > 1)
        throw InputError(path, "CompressedDataSize", "cannot apply to several data files");
    finishInfo(info, opts, path, h.get("ElementSpacing") ? "ElementSpacing" : "ElementSize");

    const uint64_t bytesPerFile = totalBytes / files.size();
    std::vector<StreamFactory> parts;
    for (const std::string& file : files) {
        const uint64_t size = fileSizeOf(file, "ElementDataFile", local ? std::string() : path);
        StreamSpec spec{file, "ElementDataFile", local ? h.dataOffset : 0, 0, bytesPerFile, {},
                        local ? std::string() : path};
        if (headerSize == -1) {
            if (size < spec.offset + bytesPerFile)
                throw InputError(file, "ElementDataFile",
                                 "data file is smaller than dims x type: expected " +
                                     std::to_string(bytesPerFile) + " bytes, found " +
                                     std::to_string(size > spec.offset ? size - spec.offset : 0));
            spec.offset = size - bytesPerFile;
        } else {
            spec.offset += uint64_t(headerSize);
        }
        if (compressed) {
            if (compressedSize > size - std::min(size, spec.offset))
                throw InputError(file, "CompressedDataSize",
                                 "is " + std::to_string(compressedSize) + " but the file holds only " +
                                     std::to_string(size - std::min(size, spec.offset)) +
                                     " bytes after the header");
            parts.push_back([spec, compressedSize] { return openInflateStream(spec, compressedSize); });
        } else {
            openPlainStream(spec);  // checks the size now; reopened when its turn comes
            parts.push_back([spec] { return openPlainStream(spec); });
        }
    }
    auto stream = parts.size() == 1 ? parts[0]() : concatStreams(std::move(parts));

    SampleConversion conv;
    conv.stored = info.type;
    conv.swapBytes = bigEndianData(path, h) != hostIsBigEndian();
    return streamSource(std::move(info), std::move(stream), conv);
}

}  // namespace svi::sparse
