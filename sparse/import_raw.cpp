// Headerless raw volumes: everything the header of other formats says comes
// from the command line (--dims, --type, --big-endian, --header-bytes, --spacing).
#include "sparse/byte_stream.h"
#include "sparse/errors.h"
#include "sparse/importers.h"

namespace svi::sparse {

std::unique_ptr<SlabSource> openRaw(const std::string& path, const ImportOptions& opts) {
    if (!opts.dims)
        throw InputError(path, "--dims", "a raw file needs --dims X,Y,Z (it has no header)");
    if (!opts.type)
        throw InputError(path, "--type", "a raw file needs --type, one of " + valueTypeNames());

    VolumeInfo info;
    info.dims = *opts.dims;
    info.type = *opts.type;
    info.sourcePath = path;
    info.sourceFormat = "raw";
    const uint64_t bytes = checkedVolumeBytes(info.dims, info.type, path, "--dims");

    // Without a header to check against, a size mismatch is the only hint of
    // wrong --dims or --type: both directions are errors.
    const uint64_t size = fileSizeOf(path, "file");
    if (opts.headerBytes > size || size - opts.headerBytes != bytes)
        throw InputError(path, "--dims",
                         "file has " + std::to_string(size) + " bytes, dims x type needs " +
                             std::to_string(bytes) +
                             (opts.headerBytes ? " after " + std::to_string(opts.headerBytes) +
                                                     " header bytes"
                                               : std::string()));
    finishInfo(info, opts, path, "--spacing");

    StreamSpec spec{path, "file", opts.headerBytes, 0, bytes, {}, {}};
    SampleConversion conv;
    conv.stored = info.type;
    conv.swapBytes = opts.bigEndian != hostIsBigEndian();
    return streamSource(std::move(info), openPlainStream(spec), conv);
}

}  // namespace svi::sparse
