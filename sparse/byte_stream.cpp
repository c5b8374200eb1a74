#include "sparse/byte_stream.h"

#include <zlib.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <sys/stat.h>

#include "sparse/errors.h"

namespace svi::sparse {

namespace {

std::string num(uint64_t v) { return std::to_string(v); }

struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
};
using FilePtr = std::unique_ptr<std::FILE, FileCloser>;

FilePtr openAt(const std::string& path, const std::string& field, uint64_t offset) {
    FilePtr f(std::fopen(path.c_str(), "rb"));
    if (!f) throw InputError(path, field, std::string("cannot open: ") + std::strerror(errno));
    if (offset > uint64_t(std::numeric_limits<off_t>::max()) ||
        fseeko(f.get(), off_t(offset), SEEK_SET) != 0)
        throw InputError(path, field, "cannot seek to byte " + num(offset));
    return f;
}

// Reads up to `size` bytes; a read error (not end of file) is an IoError
// because the input itself may well be fine.
size_t readSome(std::FILE* f, void* out, size_t size, const std::string& path) {
    size_t n = std::fread(out, 1, size, f);
    if (n < size && std::ferror(f)) throw IoError(path + ": read error: " + std::strerror(errno));
    return n;
}

// Data-file errors name the header too: that is where the user looks first.
InputError streamError(const StreamSpec& spec, const std::string& field, const std::string& message) {
    return InputError(spec.path, field,
                      message + (spec.header.empty() ? "" : " (data of " + baseName(spec.header) + ")"));
}

class PlainStream final : public ByteStream {
public:
    explicit PlainStream(const StreamSpec& spec)
        : ByteStream(spec.expected), spec_(spec), file_(openAt(spec.path, spec.field, spec.offset)) {}

    void read(std::span<std::byte> out) override {
        if (out.size() > remaining()) throw std::logic_error("read past the declared data");
        size_t n = readSome(file_.get(), out.data(), out.size(), spec_.path);
        position_ += n;
        // The size was checked when opening; a file shrinking meanwhile is still bad input.
        if (n < out.size())
            throw streamError(spec_, spec_.field,
                             "data file ends after " + num(position_) + " of " +
                                 num(expected_) + " expected bytes");
    }

    void skip(uint64_t count) override {
        if (count > remaining()) throw std::logic_error("skip past the declared data");
        if (fseeko(file_.get(), off_t(count), SEEK_CUR) != 0)
            throw streamError(spec_, spec_.field, "cannot seek");
        position_ += count;
    }

    void finish() override { file_.reset(); }

private:
    StreamSpec spec_;
    FilePtr file_;
};

class InflateStream final : public ByteStream {
public:
    InflateStream(const StreamSpec& spec, uint64_t compressedLimit)
        : ByteStream(spec.expected), spec_(spec), file_(openAt(spec.path, spec.field, spec.offset)),
          inputLeft_(compressedLimit ? compressedLimit : std::numeric_limits<uint64_t>::max()),
          declaredLimit_(compressedLimit), in_(kInputBuffer) {
        // 15 + 32: a 32 KiB window, with zlib detecting gzip or zlib framing.
        if (inflateInit2(&z_, 15 + 32) != Z_OK) throw IoError("zlib: inflateInit2 failed");
        zlib_.live = true;
        refill();
        // Name the framing in messages by what the data looks like; anything
        // that is not a zlib header is called gzip, the more common one.
        if (z_.avail_in >= 2 && (in_[0] & 0x0f) == 8 && (in_[0] * 256 + in_[1]) % 31 == 0) kind_ = "zlib";
        if (z_.avail_in == 0)
            throw streamError(spec_, spec_.field, "no " + kind_ + " data (the file ends here)");
        discard(spec.skipBefore, true);
    }

    void read(std::span<std::byte> out) override {
        if (out.size() > remaining()) throw std::logic_error("read past the declared data");
        std::byte* p = out.data();
        size_t left = out.size();
        while (left > 0) {
            // avail_out is 32-bit: large slabs go in pieces.
            uInt chunk = uInt(std::min<size_t>(left, 1u << 30));
            size_t got = inflateInto(p, chunk);
            if (got == 0) throw dataEnds(position_);
            p += got;
            left -= got;
            position_ += got;
        }
    }

    void finish() override {
        if (finished_) return;
        finished_ = true;
        // Drive inflate to the end of the stream: that verifies the trailer's
        // checksum and tells whether more data follows than the header declared.
        std::byte probe[4096];
        size_t extra = inflateInto(probe, sizeof probe);
        if (extra > 0 || !streamEnded_)
            throw streamError(spec_, spec_.field,
                             kind_ + " data is larger than dims x type: expected " + num(expected_) +
                                 " bytes, it holds more");
        if (overran_)
            warn(spec_.header.empty() ? spec_.path : spec_.header, "CompressedDataSize",
                 "declares " + num(declaredLimit_) + " bytes, but the " + kind_ + " stream is " + num(consumed_ - z_.avail_in) +
                     " bytes long; it ended cleanly with exactly the expected " + num(expected_) +
                     " bytes, so the stream was trusted");
    }

private:
    static constexpr size_t kInputBuffer = 256 * 1024;

    void refill() {
        // A declared compressed size smaller than the stream (some writers
        // store a wrong CompressedDataSize): read on to the stream's end. The
        // data is accepted only if the stream then ends cleanly with exactly
        // the expected bytes (finish() checks, and warns).
        if (z_.avail_in == 0 && inputLeft_ == 0 && declaredLimit_ > 0 && !streamEnded_ && !eof_) {
            overran_ = true;
            inputLeft_ = std::numeric_limits<uint64_t>::max();
        }
        if (z_.avail_in > 0 || inputLeft_ == 0 || eof_) return;
        size_t want = size_t(std::min<uint64_t>(in_.size(), inputLeft_));
        size_t n = readSome(file_.get(), in_.data(), want, spec_.path);
        if (n < want) eof_ = true;
        inputLeft_ -= n;
        consumed_ += n;
        z_.next_in = in_.data();
        z_.avail_in = uInt(n);
    }

    bool inputExhausted() const { return z_.avail_in == 0 && (eof_ || inputLeft_ == 0); }

    // Inflates up to `size` bytes; returns fewer only at the end of the data.
    size_t inflateInto(std::byte* out, uInt size) {
        z_.next_out = reinterpret_cast<Bytef*>(out);
        z_.avail_out = size;
        while (z_.avail_out > 0) {
            if (streamEnded_) {
                // Past a declared size the stream's own end is the end: what
                // follows it was never declared data.
                if (overran_) break;
                // Concatenated gzip members form one stream (as gunzip reads them).
                refill();
                if (inputExhausted()) break;
                if (kind_ != "gzip" || z_.next_in[0] != 0x1f)
                    throw streamError(spec_, spec_.field,
                                      "unexpected bytes after the end of the " + kind_ + " data");
                inflateReset(&z_);
                streamEnded_ = false;
            }
            refill();
            if (inputExhausted()) throw truncated();
            const uInt inBefore = z_.avail_in, outBefore = z_.avail_out;
            int rc = inflate(&z_, Z_NO_FLUSH);
            // zlib always progresses while it has input and output room; a
            // stall would loop forever, so treat one as corruption.
            if (rc != Z_STREAM_END && z_.avail_in == inBefore && z_.avail_out == outBefore)
                rc = Z_DATA_ERROR;
            if (rc == Z_STREAM_END) {
                streamEnded_ = true;
            } else if (rc == Z_DATA_ERROR || rc == Z_NEED_DICT) {
                throw streamError(spec_, spec_.field,
                                 "corrupt " + kind_ + " data" + (z_.msg ? std::string(": ") + z_.msg : ""));
            } else if (rc == Z_MEM_ERROR) {
                throw std::bad_alloc();
            } else if (rc == Z_BUF_ERROR) {
                if (inputExhausted()) throw truncated();
            } else if (rc != Z_OK) {
                throw IoError(spec_.path + ": zlib error " + std::to_string(rc));
            }
        }
        return size - z_.avail_out;
    }

    void discard(uint64_t count, bool beforeData) {
        std::vector<std::byte> scratch(size_t(std::min<uint64_t>(count, 1 << 20)));
        uint64_t done = 0;
        while (done < count) {
            uInt chunk = uInt(std::min<uint64_t>(count - done, scratch.size()));
            size_t got = inflateInto(scratch.data(), chunk);
            done += got;
            if (got < chunk) {
                if (beforeData)
                    throw streamError(spec_, spec_.skipField.empty() ? spec_.field : spec_.skipField,
                                     kind_ + " data ends after " + num(done) +
                                         " bytes, before the voxel data that starts at byte " +
                                         num(count));
                throw dataEnds(position_ + done);
            }
        }
    }

    InputError truncated() const {
        return streamError(spec_, spec_.field,
                          "truncated " + kind_ + " data (the compressed stream stops before its end)");
    }
    InputError dataEnds(uint64_t found) const {
        return streamError(spec_, spec_.field,
                          kind_ + " data is smaller than dims x type: expected " + num(expected_) +
                              " bytes, found " + num(found));
    }

    StreamSpec spec_;
    FilePtr file_;
    uint64_t inputLeft_;
    uint64_t declaredLimit_ = 0;  // CompressedDataSize, 0: none
    uint64_t consumed_ = 0;       // compressed bytes read from the file
    bool overran_ = false;        // read past declaredLimit_
    bool eof_ = false;
    bool streamEnded_ = false;
    bool finished_ = false;
    std::string kind_ = "gzip";
    std::vector<Bytef> in_;
    // Released by a member's destructor, which also runs when the
    // constructor throws (a short stream ends there, before vox_offset).
    struct ZStream {
        z_stream stream{};
        bool live = false;
        ~ZStream() {
            if (live) inflateEnd(&stream);
        }
    } zlib_;
    z_stream& z_ = zlib_.stream;
};

class ConcatStream final : public ByteStream {
public:
    ConcatStream(std::vector<StreamFactory> parts)
        : ByteStream(std::numeric_limits<uint64_t>::max()), parts_(std::move(parts)) {}

    void read(std::span<std::byte> out) override {
        while (!out.empty()) {
            if (!current_ || current_->remaining() == 0) next();
            size_t n = size_t(std::min<uint64_t>(out.size(), current_->remaining()));
            current_->read(out.first(n));
            out = out.subspan(n);
            position_ += n;
        }
    }

    void finish() override {
        if (current_) current_->finish();
        current_.reset();
        if (index_ < parts_.size())
            throw std::logic_error("concatenated stream finished before its last part");
    }

private:
    void next() {
        if (current_) current_->finish();
        current_.reset();
        if (index_ >= parts_.size()) throw std::logic_error("read past the last data file");
        current_ = parts_[index_++]();
    }

    std::vector<StreamFactory> parts_;
    size_t index_ = 0;
    std::unique_ptr<ByteStream> current_;
};


class StreamSource final : public SlabSource {
public:
    StreamSource(VolumeInfo info, std::unique_ptr<ByteStream> stream, SampleConversion conv)
        : info_(std::move(info)), stream_(std::move(stream)), conv_(conv) {}

    const VolumeInfo& info() const override { return info_; }

    void readSlices(uint64_t count, std::span<std::byte> out) override {
        if (count > remainingSlices()) throw std::out_of_range("readSlices past the last slice");
        const uint64_t elements = count * info_.dims[0] * info_.dims[1];
        if (out.size() != elements * bytesOf(info_.type))
            throw std::invalid_argument("readSlices: buffer size does not match the slab");
        if (conv_.scale)
            readScaled(elements, out);
        else
            readDirect(out);
        slicesRead_ += count;
        if (remainingSlices() == 0) stream_->finish();
    }

private:
    void readDirect(std::span<std::byte> out) {
        stream_->read(out);
        if (conv_.swapBytes) swapBytesInPlace(out, bytesOf(conv_.stored));
    }

    // Scaled values are delivered as f32; the stored elements go through a
    // bounded scratch buffer so the slab is the only large allocation.
    void readScaled(uint64_t elements, std::span<std::byte> out) {
        const size_t storedSize = bytesOf(conv_.stored);
        constexpr uint64_t kChunk = 1 << 18;
        scratch_.resize(size_t(std::min(elements, kChunk)) * storedSize);
        float* dst = reinterpret_cast<float*>(out.data());
        for (uint64_t done = 0; done < elements;) {
            size_t n = size_t(std::min(elements - done, kChunk));
            std::span<std::byte> chunk(scratch_.data(), n * storedSize);
            stream_->read(chunk);
            if (conv_.swapBytes) swapBytesInPlace(chunk, storedSize);
            for (size_t i = 0; i < n; ++i) {
                float v = float(valueAt(conv_.stored, chunk.data(), i) * conv_.slope +
                                conv_.intercept);
                std::memcpy(dst + done + i, &v, sizeof v);
            }
            done += n;
        }
    }

    VolumeInfo info_;
    std::unique_ptr<ByteStream> stream_;
    SampleConversion conv_;
    std::vector<std::byte> scratch_;
};

}  // namespace

void ByteStream::skip(uint64_t count) {
    std::vector<std::byte> scratch(size_t(std::min<uint64_t>(count, 1 << 20)));
    while (count > 0) {
        size_t n = size_t(std::min<uint64_t>(count, scratch.size()));
        read(std::span(scratch.data(), n));
        count -= n;
    }
}

uint64_t fileSizeOf(const std::string& path, const std::string& field,
                    const std::string& referencedBy) {
    struct stat st {};
    std::string by = referencedBy.empty() ? "" : " (named by " + baseName(referencedBy) + ")";
    if (::stat(path.c_str(), &st) != 0)
        throw InputError(path, field, std::string("cannot open") + by + ": " +
                                          std::strerror(errno));
    if (!S_ISREG(st.st_mode)) throw InputError(path, field, "not a regular file" + by);
    return uint64_t(st.st_size);
}

std::unique_ptr<ByteStream> openPlainStream(const StreamSpec& spec, bool allowTrailing) {
    const uint64_t size = fileSizeOf(spec.path, spec.field);
    const uint64_t offset = spec.offset + spec.skipBefore;
    if (offset > size)
        throw streamError(spec, spec.skipField.empty() ? spec.field : spec.skipField,
                         "data should start at byte " + num(offset) + " but the file has only " +
                             num(size) + " bytes");
    const uint64_t found = size - offset;
    if (found < spec.expected)
        throw streamError(spec, spec.field,
                         "data file is smaller than dims x type: expected " + num(spec.expected) +
                             " bytes, found " + num(found));
    if (found > spec.expected && !allowTrailing)
        throw streamError(spec, spec.field,
                         "data file is larger than dims x type: expected " + num(spec.expected) +
                             " bytes, found " + num(found));
    StreamSpec s = spec;
    s.offset = offset;
    s.skipBefore = 0;
    return std::make_unique<PlainStream>(s);
}

std::unique_ptr<ByteStream> openInflateStream(const StreamSpec& spec, uint64_t compressedLimit) {
    const uint64_t size = fileSizeOf(spec.path, spec.field);
    if (spec.offset > size)
        throw streamError(spec, spec.field,
                         "compressed data should start at byte " + num(spec.offset) +
                             " but the file has only " + num(size) + " bytes");
    if (compressedLimit > size - spec.offset)
        throw streamError(spec, spec.field,
                         "file has " + num(size - spec.offset) + " bytes of compressed data, " +
                             num(compressedLimit) + " declared");
    return std::make_unique<InflateStream>(spec, compressedLimit);
}

std::unique_ptr<ByteStream> concatStreams(std::vector<StreamFactory> parts) {
    return std::make_unique<ConcatStream>(std::move(parts));
}

std::unique_ptr<SlabSource> streamSource(VolumeInfo info, std::unique_ptr<ByteStream> stream,
                                         SampleConversion conversion) {
    return std::make_unique<StreamSource>(std::move(info), std::move(stream), conversion);
}

uint64_t checkedVolumeBytes(const Dims& dims, ValueType type, const std::string& file,
                            const std::string& field) {
    uint64_t bytes = bytesOf(type);
    for (uint64_t d : dims) {
        if (d == 0) throw InputError(file, field, "every size must be at least 1");
        if (__builtin_mul_overflow(bytes, d, &bytes) || bytes > kMaxVolumeBytes)
            throw InputError(file, field,
                             "sizes " + num(dims[0]) + " x " + num(dims[1]) + " x " + num(dims[2]) +
                                 " of " + std::string(nameOf(type)) +
                                 " exceed the largest volume svi accepts (2^50 bytes)");
    }
    return bytes;
}

void finishInfo(VolumeInfo& info, const ImportOptions& opts, const std::string& file,
                const std::string& spacingField) {
    std::string field = spacingField;
    if (opts.spacing) {
        info.spacing = *opts.spacing;
        field = "--spacing";
    }
    for (double s : info.spacing)
        if (!std::isfinite(s) || s <= 0)
            throw InputError(file, field,
                             "spacing must be finite and positive, got " + numberText(s));
    for (double o : info.origin)
        if (!std::isfinite(o)) throw InputError(file, "origin", "origin must be finite");
    validate(info, file);
}

bool hostIsBigEndian() { return std::endian::native == std::endian::big; }

void swapBytesInPlace(std::span<std::byte> data, size_t elementSize) {
    if (elementSize <= 1) return;
    for (size_t i = 0; i + elementSize <= data.size(); i += elementSize)
        std::reverse(data.begin() + i, data.begin() + i + elementSize);
}

std::string_view trim(std::string_view s) {
    const char* ws = " \t\r\n\f\v";
    size_t b = s.find_first_not_of(ws);
    if (b == std::string_view::npos) return {};
    size_t e = s.find_last_not_of(ws);
    return s.substr(b, e - b + 1);
}

std::string toLower(std::string_view s) {
    std::string r(s);
    for (char& c : r) c = char(std::tolower(static_cast<unsigned char>(c)));
    return r;
}

std::vector<std::string_view> splitWords(std::string_view s) {
    std::vector<std::string_view> words;
    const char* ws = " \t\r\n\f\v";
    size_t i = s.find_first_not_of(ws);
    while (i != std::string_view::npos) {
        size_t e = s.find_first_of(ws, i);
        words.push_back(s.substr(i, e == std::string_view::npos ? e : e - i));
        i = e == std::string_view::npos ? e : s.find_first_not_of(ws, e);
    }
    return words;
}

namespace {
std::string_view dropPlus(std::string_view t) {
    return (t.size() > 1 && t[0] == '+') ? t.substr(1) : t;
}
std::string quoted(std::string_view t) {
    // Garbage headers may hold anything: keep messages short and printable.
    std::string s;
    for (char c : t.substr(0, 40)) s += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
    if (t.size() > 40) s += "...";
    return "'" + s + "'";
}
}  // namespace

int64_t parseInt(std::string_view text, const std::string& file, const std::string& field) {
    std::string_view t = dropPlus(trim(text));
    int64_t v = 0;
    auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec == std::errc::result_out_of_range)
        throw InputError(file, field, quoted(t) + " is out of range");
    if (ec != std::errc() || end != t.data() + t.size() || t.empty())
        throw InputError(file, field, quoted(t) + " is not an integer");
    return v;
}

double parseDouble(std::string_view text, const std::string& file, const std::string& field) {
    std::string_view t = dropPlus(trim(text));
    double v = 0;
    auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec == std::errc::result_out_of_range)
        throw InputError(file, field, quoted(t) + " is out of range");
    if (ec != std::errc() || end != t.data() + t.size() || t.empty())
        throw InputError(file, field, quoted(t) + " is not a number");
    return v;
}

Dims parseDims(const std::vector<std::string_view>& words, const std::string& file,
               const std::string& field) {
    if (words.size() != 3)
        throw InputError(file, field, "expected 3 sizes, found " + num(words.size()));
    Dims d{};
    for (size_t i = 0; i < 3; ++i) {
        int64_t v = parseInt(words[i], file, field);
        if (v <= 0) throw InputError(file, field, "sizes must be positive, got " + std::to_string(v));
        d[i] = uint64_t(v);
    }
    return d;
}

std::vector<std::string> expandFilePattern(std::string_view pattern, int64_t first, int64_t last,
                                           int64_t step, uint64_t maxFiles,
                                           const std::string& file, const std::string& field) {
    // Rebuild the pattern as a format we know is safe for one long long.
    std::string format;
    int conversions = 0;
    for (size_t i = 0; i < pattern.size(); ++i) {
        char c = pattern[i];
        if (c != '%') {
            format += c;
            continue;
        }
        if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
            format += "%%";
            ++i;
            continue;
        }
        size_t j = i + 1;
        while (j < pattern.size() && std::strchr("-+ 0#", pattern[j])) ++j;
        size_t widthStart = j;
        while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j]))) ++j;
        if (j - widthStart > 2)
            throw InputError(file, field, "file name pattern " + quoted(pattern) + " has too wide a field");
        if (j >= pattern.size() || !std::strchr("diu", pattern[j]))
            throw InputError(file, field,
                             "file name pattern " + quoted(pattern) +
                                 " must hold one integer conversion such as %d or %03d");
        format += std::string(pattern.substr(i, j - i)) + "ll" + pattern[j];
        ++conversions;
        i = j;
    }
    if (conversions != 1)
        throw InputError(file, field,
                         "file name pattern " + quoted(pattern) +
                             " must hold exactly one integer conversion such as %d");
    constexpr int64_t kLimit = int64_t(1) << 60;
    if (step == 0) throw InputError(file, field, "file name pattern step must not be 0");
    // Compared, not std::abs'ed: the absolute value of INT64_MIN overflows.
    auto outside = [&](int64_t v) { return v < -kLimit || v > kLimit; };
    if (outside(first) || outside(last) || outside(step))
        throw InputError(file, field, "file name pattern numbers are out of range");
    if ((step > 0 && last < first) || (step < 0 && last > first))
        throw InputError(file, field,
                         "file name pattern range " + std::to_string(first) + ".." +
                             std::to_string(last) + " cannot be walked with step " +
                             std::to_string(step));
    uint64_t count = uint64_t((last - first) / step) + 1;
    if (count > maxFiles)
        throw InputError(file, field,
                         "file name pattern names " + num(count) + " files, more than the " +
                             num(maxFiles) + " the sizes allow");
    std::vector<std::string> names;
    names.reserve(size_t(count));
    for (uint64_t k = 0; k < count; ++k) {
        long long index = first + int64_t(k) * step;
        char buf[4096];
        int n = std::snprintf(buf, sizeof buf, format.c_str(), index);
        if (n < 0 || size_t(n) >= sizeof buf)
            throw InputError(file, field, "file name pattern gives too long a name");
        names.emplace_back(buf, size_t(n));
    }
    return names;
}

std::string resolveBeside(const std::string& header, const std::string& name) {
    std::filesystem::path p(name);
    if (p.is_absolute()) return name;
    return (std::filesystem::path(header).parent_path() / p).string();
}

std::string numberText(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

std::string baseName(const std::string& path) {
    return std::filesystem::path(path).filename().string();
}

}  // namespace svi::sparse
