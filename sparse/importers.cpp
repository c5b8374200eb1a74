// Format dispatch: an explicit --format, else the extension, else the first
// bytes of the file.
#include "sparse/importers.h"

#include <cstdio>
#include <cstring>
#include <filesystem>

#include "sparse/byte_stream.h"
#include "sparse/errors.h"

namespace svi::sparse {

namespace {

using Opener = std::unique_ptr<SlabSource> (*)(const std::string&, const ImportOptions&);

struct Format {
    const char* name;
    std::vector<std::string> aliases;  // accepted by ImportOptions::format
    Opener open;
};

const std::vector<Format>& formats() {
    static const std::vector<Format> kFormats = {
        {"raw", {"raw", "bin", "dat"}, openRaw},
        {"nrrd", {"nrrd", "nhdr"}, openNrrd},
        {"metaimage", {"metaimage", "mhd", "mha", "meta"}, openMetaImage},
        {"nifti", {"nifti", "nii", "nifti1"}, openNifti},
        {"vdb", {"vdb", "openvdb"}, openVdb},
        {"tiff", {"tiff", "tif"}, openTiff},
        {"dicom", {"dicom", "dcm"}, openDicom},
    };
    return kFormats;
}

Opener byName(const std::string& path, const std::string& name) {
    const std::string n = toLower(name);
    for (const auto& f : formats())
        for (const auto& a : f.aliases)
            if (a == n) return f.open;
    throw InputError(path, "--format", "unknown format '" + name + "'; known: " + knownFormats());
}

std::string extensionOf(const std::string& path) {
    std::string name = toLower(std::filesystem::path(path).filename().string());
    if (name.size() > 7 && name.ends_with(".nii.gz")) return ".nii.gz";
    return toLower(std::filesystem::path(name).extension().string());
}

Opener byExtension(const std::string& ext, const ImportOptions& opts) {
    if (ext == ".nrrd" || ext == ".nhdr") return openNrrd;
    if (ext == ".mhd" || ext == ".mha") return openMetaImage;
    if (ext == ".nii" || ext == ".nii.gz") return openNifti;
    if (ext == ".vdb") return openVdb;
    if (ext == ".tif" || ext == ".tiff") return openTiff;
    if (ext == ".dcm") return openDicom;
    if ((ext == ".raw" || ext == ".bin" || ext == ".dat") && opts.dims) return openRaw;
    return nullptr;
}

bool gzipped(const unsigned char* b, size_t n) { return n >= 2 && b[0] == 0x1f && b[1] == 0x8b; }

// A gzip file is taken for NIfTI only when its inflated start says so.
bool gzippedNifti(const std::string& path) {
    try {
        StreamSpec spec{path, "", 0, 0, 4, {}, {}};
        std::byte b[4];
        openInflateStream(spec)->read(b);
        int32_t le = int32_t(uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24);
        int32_t be = int32_t(uint32_t(b[3]) | uint32_t(b[2]) << 8 | uint32_t(b[1]) << 16 | uint32_t(b[0]) << 24);
        return le == 348 || be == 348;
    } catch (const InputError&) {
        return false;
    }
}

Opener byContent(const std::string& path) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), std::fclose);
    if (!f) throw InputError(path, "", std::string("cannot open: ") + std::strerror(errno));
    unsigned char b[512] = {};
    const size_t n = std::fread(b, 1, sizeof b, f.get());
    if (n == 0) throw InputError(path, "format", "the file is empty; known formats: " + knownFormats());
    const std::string_view text(reinterpret_cast<const char*>(b), n);

    if (text.starts_with("NRRD000")) return openNrrd;
    if (n >= 132 && std::memcmp(b + 128, "DICM", 4) == 0) return openDicom;  // the DICOM file preamble
    if (n >= 4 && ((b[0] == 'I' && b[1] == 'I' && (b[2] == 42 || b[2] == 43) && b[3] == 0) ||
                   (b[0] == 'M' && b[1] == 'M' && b[2] == 0 && (b[3] == 42 || b[3] == 43))))
        return openTiff;  // classic and BigTIFF, either byte order
    if (n >= 4 && b[0] == 0x20 && b[1] == 0x42 && b[2] == 0x44 && b[3] == 0x56) return openVdb;
    if (n >= 4) {
        const uint32_t le = uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24;
        const uint32_t be = uint32_t(b[3]) | uint32_t(b[2]) << 8 | uint32_t(b[1]) << 16 | uint32_t(b[0]) << 24;
        if (le == 348 || be == 348) return openNifti;
    }
    if (gzipped(b, n) && gzippedNifti(path)) return openNifti;
    // MetaImage headers have no magic; their first key is nearly always one of these.
    std::string_view start = trim(text);
    for (std::string_view key : {"ObjectType", "NDims"})
        if (start.starts_with(key) && trim(start.substr(key.size())).starts_with("="))
            return openMetaImage;
    return nullptr;
}

}  // namespace

std::string knownFormats() {
    return "raw (.raw, .bin, .dat with --dims and --type), nrrd (.nrrd, .nhdr), "
           "metaimage (.mhd, .mha), nifti (.nii, .nii.gz), vdb (.vdb), tiff (.tif, .tiff: multi-page, or a folder "
           "of slices), dicom (a folder holding one series, one .dcm slice, or the files of one series)";
}

std::unique_ptr<SlabSource> openVolume(const std::string& path, const ImportOptions& opts) {
    if (!opts.format.empty()) return byName(path, opts.format)(path, opts);
    // A folder is a stack of slices, one file each: TIFF when it holds TIFF
    // files, else a DICOM series.
    if (std::filesystem::is_directory(path)) {
        for (const auto& e : std::filesystem::directory_iterator(path)) {
            const std::string x = toLower(e.path().extension().string());
            if (x == ".tif" || x == ".tiff") return openTiff(path, opts);
        }
        return openDicom(path, opts);
    }
    fileSizeOf(path, "");  // a clear message for a missing file before any guessing
    const std::string ext = extensionOf(path);
    if (Opener open = byExtension(ext, opts)) return open(path, opts);
    if (Opener open = byContent(path)) return open(path, opts);
    // Headerless data is raw when the user described it or its name says so;
    // openRaw then names the missing option.
    if (opts.dims || opts.type || ext == ".raw" || ext == ".bin" || ext == ".dat")
        return openRaw(path, opts);
    throw InputError(path, "format", "unrecognised file format; known formats: " + knownFormats());
}

}  // namespace svi::sparse
