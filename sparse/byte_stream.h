// Internals shared by the importers: sequential byte readers over plain,
// gzip/zlib-compressed and concatenated files, a SlabSource that reads a
// ByteStream slice by slice, and checked parsing of header values.
// Not part of the public API of svi::sparse.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sparse/importers.h"
#include "sparse/slab_source.h"
#include "sparse/types.h"

namespace svi::sparse {

/// A forward-only reader. Every read either fills its buffer completely or
/// throws InputError naming the file and the field the data belongs to, so an
/// importer never sees a short read.
class ByteStream {
public:
    virtual ~ByteStream() = default;

    virtual void read(std::span<std::byte> out) = 0;
    virtual void skip(uint64_t count);

    /// Called once all expected bytes were read: throws when the stream holds
    /// more data than the header declared, or when compressed data turns out
    /// corrupt only at its end (gzip keeps its checksum in the trailer).
    virtual void finish() = 0;

    /// Bytes the header says the stream holds, and bytes delivered so far
    /// (skipped ones included).
    uint64_t expected() const { return expected_; }
    uint64_t position() const { return position_; }
    uint64_t remaining() const { return expected_ - position_; }

protected:
    explicit ByteStream(uint64_t expected) : expected_(expected) {}
    uint64_t expected_ = 0;
    uint64_t position_ = 0;
};

/// Where a stream's bytes are and what the importer expects of them; the
/// names make error messages point at the header field to fix.
struct StreamSpec {
    std::string path;         // the data file
    std::string field;        // header field that names or locates the data
    uint64_t offset = 0;      // file bytes before the (possibly compressed) data
    uint64_t skipBefore = 0;  // inflated bytes to discard before the data
    uint64_t expected = 0;    // bytes the header says the data has
    std::string skipField;    // field to blame when the data ends within skipBefore
    std::string header;       // the header naming this data file, if another file
};

/// Plain bytes [offset, offset + expected) of a file. Checks the file size up
/// front: fewer bytes is an error, and so is more unless `allowTrailing`.
std::unique_ptr<ByteStream> openPlainStream(const StreamSpec&, bool allowTrailing = false);

/// gzip- or zlib-wrapped deflate data starting at `offset` (format detected
/// from its header), inflated on the fly. `compressedLimit` (0 = to the end
/// of the file) bounds the compressed bytes read, for MetaImage's
/// CompressedDataSize. Concatenated gzip members are read as one stream.
std::unique_ptr<ByteStream> openInflateStream(const StreamSpec&, uint64_t compressedLimit = 0);

/// Streams read one after the other, each opened when the previous one ends,
/// so a volume split into thousands of files keeps one file open.
using StreamFactory = std::function<std::unique_ptr<ByteStream>()>;
std::unique_ptr<ByteStream> concatStreams(std::vector<StreamFactory> parts);

/// Size of a file; InputError "no such file" / "not a regular file" otherwise.
uint64_t fileSizeOf(const std::string& path, const std::string& field,
                    const std::string& referencedBy = {});

/// How a stored element becomes a delivered one.
struct SampleConversion {
    ValueType stored = ValueType::U8;  // type in the file
    bool swapBytes = false;            // file byte order differs from the host's
    bool scale = false;                // deliver f32 value * slope + intercept
    double slope = 1, intercept = 0;
};

/// A SlabSource that reads `stream` front to back: slice after slice of
/// dims.x * dims.y elements; calls stream->finish() after the last slice.
std::unique_ptr<SlabSource> streamSource(VolumeInfo info, std::unique_ptr<ByteStream> stream,
                                         SampleConversion conversion);

/// Bytes of a volume of `dims` in `type`; InputError naming `field` when a
/// dimension is zero or the product overflows or exceeds kMaxVolumeBytes.
constexpr uint64_t kMaxVolumeBytes = uint64_t(1) << 50;
uint64_t checkedVolumeBytes(const Dims& dims, ValueType type, const std::string& file,
                            const std::string& field);

/// Applies the options every importer honours (spacing override), checks the
/// spacing is finite and positive (InputError naming `spacingField`) and calls
/// validate(). Importers call it last, before creating their source.
void finishInfo(VolumeInfo& info, const ImportOptions& opts, const std::string& file,
                const std::string& spacingField);

bool hostIsBigEndian();
void swapBytesInPlace(std::span<std::byte> data, size_t elementSize);

// ---- header text parsing ----------------------------------------------------

std::string_view trim(std::string_view);
std::string toLower(std::string_view);
/// Splits at runs of whitespace.
std::vector<std::string_view> splitWords(std::string_view);

/// Strict number parsing: the whole text must be the number. On failure throw
/// InputError(file, field, "<what> '<text>' is not ...").
int64_t parseInt(std::string_view text, const std::string& file, const std::string& field);
double parseDouble(std::string_view text, const std::string& file, const std::string& field);

/// Three positive sizes; negative, zero or non-integer entries are errors.
Dims parseDims(const std::vector<std::string_view>& words, const std::string& file,
               const std::string& field);

/// Expands a printf-style file-name pattern with one integer conversion
/// (%d, %03d, %i, %u, plus %% literals), as NRRD and MetaImage use for
/// one-file-per-slice data. Throws InputError naming `field` for other patterns.
std::vector<std::string> expandFilePattern(std::string_view pattern, int64_t first, int64_t last,
                                           int64_t step, uint64_t maxFiles,
                                           const std::string& file, const std::string& field);

/// `name` relative to the folder of `header` unless absolute.
std::string resolveBeside(const std::string& header, const std::string& name);

/// A number as a message shows it: "0.5", "nan", "1e+07" (not "0.500000").
std::string numberText(double);

/// File name part of a path, for shorter messages.
std::string baseName(const std::string& path);

}  // namespace svi::sparse
