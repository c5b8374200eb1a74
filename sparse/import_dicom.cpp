// DICOM series: a folder of single-frame slices of one series, or a
// multi-frame (enhanced) file whose frames are the slices, read through
// GDCM (which decodes every transfer syntax it knows, compressed ones too).
// A frame's position comes from its Per-frame Functional Groups (Plane
// Position), its rescale from them or the Shared Functional Groups (Pixel
// Value Transformation); frames and single-frame files of one series are
// sorted together, so each is one slice.
//
// At open only the headers are read (up to the pixel data): the slices are
// sorted by their position along the slice normal, not by file name, and
// checked to form one regular volume (one series, one size, one pixel
// format, one orientation, evenly spaced). Pixels are decoded slice by slice
// as the conversion asks for them, so a series of any length converts in the
// memory of a few slices; a multi-frame file is decoded whole (in the child)
// for each run of its frames a read asks for.
//
// Geometry, DICOM's patient frame being LPS: ImageOrientationPatient gives
// the directions of index axes i (along a row) and j (down a column),
// PixelSpacing their spacing, and the sorted ImagePositionPatient the origin
// and the k axis; all converted to RAS (x and y negated), like NRRD and
// MetaImage LPS. Values: RescaleSlope and RescaleIntercept are applied; the
// result is int16 when both are whole numbers and every stored value maps
// inside int16 (CT in Hounsfield units), else float32; without a rescale the
// stored type is kept.
//
// GDCM runs in a child process. Debian's GDCM keeps its assertions, and
// damaged files that pass our own Part 10 walk still reach them (fuzz
// findings: an element GDCM reads past, a pixel codec's bit depths), which
// would abort svi. A forked child parses each header, and decodes each
// slice's pixels into a pipe; a child that dies makes the file bad input,
// named, instead. The cost is two forks per file (0.5 to 1.5 ms each).
#include <gdcmAttribute.h>
#include <gdcmImageHelper.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmStringFilter.h>
#include <gdcmTrace.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <vector>

#include <csignal>
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "sparse/byte_stream.h"
#include "sparse/errors.h"
#include "sparse/importers.h"

namespace svi::sparse {

namespace {

namespace fs = std::filesystem;

struct Slice {
    std::string path;
    uint32_t frame = 0, frames = 1;  // this slice's frame of the file, of how many
    Vec3d position{0, 0, 0};  // ImagePositionPatient, LPS
    double along = 0;         // position along the slice normal
    double slope = 1, intercept = 0;
    /// The file, and the frame of a multi-frame one, for messages.
    std::string label() const { return frames > 1 ? path + " (frame " + std::to_string(frame + 1) + ")" : path; }
};

struct SeriesFormat {
    std::vector<unsigned int> dims;
    gdcm::PixelFormat pixel;
    std::vector<double> cosines, spacing;
    std::string series;
};

std::string tagText(const gdcm::File& f, uint16_t group, uint16_t element) {
    gdcm::StringFilter sf;
    sf.SetFile(f);
    std::string s = sf.ToString(gdcm::Tag(group, element));
    while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
    return s;
}

/// Walks a Part 10 file's data elements (the meta group, then the data set
/// in explicit or implicit VR little endian, to the end of the file) and
/// checks that each fits in the file and that the attributes GDCM reads as
/// numbers have their dictionary's value representation. GDCM, as Debian builds it, keeps its
/// assertions, and a file cut inside an element aborts the process there
/// rather than failing the read; this walk refuses such files first. A file
/// without the 128-byte preamble and "DICM" is not read at all: GDCM's
/// guesses at such data asserted on damaged input and allocated the 4 GiB
/// a garbled length asked for (libFuzzer, fuzz_dicom). Big endian and
/// deflated data sets are left to GDCM.
class Part10Walk {
public:
    /// Reads element headers only (and the transfer syntax), seeking over
    /// values: the pixel data is read once, later, by GDCM.
    explicit Part10Walk(const std::string& path) : path_(path), in_(path, std::ios::binary) {
        std::error_code ec;
        size_ = size_t(fs::file_size(path, ec));
        if (ec || !in_) size_ = 0;  // unreadable: GDCM says so
    }

    /// False for a file that is not Part 10 (no preamble and "DICM"); throws
    /// InputError for one that is and is cut or malformed.
    bool check() {
        if (size_ < 132 || bytesAt(128, 4) != "DICM") return false;
        size_t pos = 132;
        std::string syntax;
        // The meta group starts with its own length, (0002,0000) UL: a file cut
        // between meta elements must not pass for one that ends there.
        if (u16(pos) == 0x0002 && u16(pos + 2) == 0x0000 && bytesAt(pos + 4, 2) == "UL" && u16(pos + 6) == 4)
            need(pos + 12, u32(pos + 8));
        while (pos + 4 <= size_ && u16(pos) == 0x0002) {
            const bool isSyntax = u16(pos + 2) == 0x0010;  // TransferSyntaxUID
            const size_t value = element(pos, /*explicitVr=*/true, 0);
            if (isSyntax) syntax = bytesAt(value, std::min<size_t>(pos - value, 64));
        }
        while (!syntax.empty() && (syntax.back() == '\0' || syntax.back() == ' ')) syntax.pop_back();
        if (syntax == "1.2.840.10008.1.2.2" || syntax == "1.2.840.10008.1.2.1.99") return true;  // big endian, deflated
        const bool explicitVr = syntax != "1.2.840.10008.1.2";
        // To the end: GDCM's full read parses what follows the pixel data too.
        while (pos < size_) element(pos, explicitVr, 0);
        return true;
    }

private:
    static constexpr uint32_t kUndefined = 0xffffffffu;

    [[noreturn]] void truncated(size_t at) const {
        throw InputError(path_, "file", "truncated: a data element at byte " + std::to_string(at) +
                                            " runs past the end of the file (" + std::to_string(size_) +
                                            " bytes)");
    }
    void need(size_t at, size_t n) const {
        if (at > size_ || size_ - at < n) truncated(at);
    }
    std::string bytesAt(size_t at, size_t n) {
        need(at, n);
        std::string b(n, '\0');
        in_.seekg(std::streamoff(at));
        if (!in_.read(b.data(), std::streamsize(n))) throw IoError("cannot read " + path_);
        return b;
    }
    uint16_t u16(size_t at) {
        const std::string b = bytesAt(at, 2);
        return uint16_t(uint8_t(b[0]) | uint8_t(b[1]) << 8);
    }
    uint32_t u32(size_t at) {
        const std::string b = bytesAt(at, 4);
        uint32_t v;
        std::memcpy(&v, b.data(), 4);
        return v;
    }

    /// Steps over the element at pos; returns where its value starts.
    size_t element(size_t& pos, bool explicitVr, int depth) {
        if (depth > 32) throw InputError(path_, "file", "sequences nested more than 32 deep");
        const size_t start = pos;
        const uint16_t group = u16(pos), elem = u16(pos + 2);
        pos += 4;
        uint32_t length;
        bool sequence = false;
        if (group == 0xfffe) {  // an item or a delimiter: always a 4-byte length
            length = u32(pos);
            pos += 4;
        } else if (explicitVr) {
            const std::string vr = bytesAt(pos, 2);
            static const char* const kVrs[] = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FD", "FL", "IS", "LO",
                                               "LT", "OB", "OD", "OF", "OL", "OV", "OW", "PN", "SH", "SL", "SQ",
                                               "SS", "ST", "SV", "TM", "UC", "UI", "UL", "UN", "UR", "US", "UT", "UV"};
            if (std::find_if(std::begin(kVrs), std::end(kVrs), [&](const char* v) { return vr == v; }) == std::end(kVrs))
                throw InputError(path_, "file", "a data element at byte " + std::to_string(start) +
                                                    " has no valid value representation");  // GDCM asserts on it
            if (const char* want = typedVr(group, elem); want && depth == 0 && vr != want)
                throw InputError(path_, tagName(group, elem), "has value representation " + vr + ", not " + want);
            pos += 2;
            static const char* const kLong[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ", "SV", "UC", "UN", "UR", "UT", "UV"};
            if (std::find_if(std::begin(kLong), std::end(kLong), [&](const char* v) { return vr == v; }) != std::end(kLong)) {
                length = u32(pos + 2);
                pos += 6;
            } else {
                length = u16(pos);
                pos += 2;
            }
            sequence = vr == "SQ" || (length == kUndefined && vr == "UN");
        } else {
            length = u32(pos);
            pos += 4;
            sequence = length == kUndefined;
        }
        const size_t value = pos;
        if (group == 0x0028 && elem == 0x0002 && length == 2 && depth == 0 && u16(pos) != 1)
            // GDCM asserts on more than 4; svi reads one sample per pixel.
            throw InputError(path_, "SamplesPerPixel", "is " + std::to_string(u16(pos)) +
                                                           ": only single-sample (grey) images are read");
        if (length != kUndefined) {
            need(pos, length);
            pos += length;
            return value;
        }
        if (group == 0xfffe && elem == 0xe000) {  // an item of undefined length: a nested data set
            while (!(u16(pos) == 0xfffe && u16(pos + 2) == 0xe00d)) element(pos, explicitVr, depth + 1);
            element(pos, explicitVr, depth + 1);  // the item delimiter
            return value;
        }
        if (!sequence && !(group == 0x7fe0 && elem == 0x0010)) truncated(start);  // undefined length elsewhere
        // A sequence (or encapsulated pixel data): items up to the sequence delimiter.
        while (!(u16(pos) == 0xfffe && u16(pos + 2) == 0xe0dd)) element(pos, explicitVr, depth + 1);
        element(pos, explicitVr, depth + 1);
        return value;
    }

    /// The attributes GDCM reads into typed values, which it asserts on when
    /// the file gives them another value representation.
    static const char* typedVr(uint16_t group, uint16_t elem) {
        if (group == 0x0028) {
            switch (elem) {
            case 0x0002: case 0x0006: case 0x0010: case 0x0011: case 0x0100: case 0x0101: case 0x0102: case 0x0103:
                return "US";
            case 0x0004: return "CS";
            case 0x0008: return "IS";
            case 0x0030: case 0x1052: case 0x1053: return "DS";
            }
        }
        if (group == 0x0020 && (elem == 0x0032 || elem == 0x0037)) return "DS";
        return nullptr;
    }
    static std::string tagName(uint16_t group, uint16_t elem) {
        char buf[16];
        std::snprintf(buf, sizeof buf, "(%04x,%04x)", group, elem);
        return buf;
    }

    std::string path_;
    std::ifstream in_;
    size_t size_ = 0;
};

/// Runs `work` in a forked child and returns the bytes it wrote to the fd it
/// is given. An InputError the child throws comes back as the same error; a
/// child that dies (a GDCM assertion, or out of memory under its limit)
/// becomes InputError(file, "file", ...). The child never returns into the
/// caller's code: it leaves by _exit, so nothing of the parent's state (temp
/// files, destructors) runs twice.
std::vector<char> inChildProcess(const std::string& file, const std::function<void(int fd)>& work) {
    int out[2];
    if (::pipe(out) != 0) throw IoError("cannot create a pipe to read " + file + ": " + std::strerror(errno));
    std::fflush(nullptr);
    const pid_t pid = ::fork();
    if (pid < 0) {
        ::close(out[0]);
        ::close(out[1]);
        throw IoError("cannot fork to read " + file + ": " + std::strerror(errno));
    }
    if (pid == 0) {
        ::close(out[0]);
        std::signal(SIGPIPE, SIG_DFL);
        // GDCM's assertion text would read as svi crashing: the parent names
        // the file and what happened instead.
        const int devNull = ::open("/dev/null", O_WRONLY);
        if (devNull >= 0) ::dup2(devNull, STDERR_FILENO);
        // A bound on the child's own allocations: a damaged length field
        // asks GDCM for gigabytes (a fuzz finding), which it would then try
        // to read. Beyond what the process maps already: 512 MiB, plus 16
        // times the file (a compressed slice decodes to more than its file).
        rlimit lim{};
        std::error_code ec;
        const uint64_t fileBytes = std::filesystem::file_size(file, ec);
        if (::getrlimit(RLIMIT_AS, &lim) == 0) {
            std::ifstream statm("/proc/self/statm");
            uint64_t pages = 0;
            if (statm >> pages) {
                const rlim_t cap = rlim_t(pages) * rlim_t(::sysconf(_SC_PAGESIZE)) + (rlim_t(512) << 20) +
                                   rlim_t(ec ? 0 : fileBytes) * 16;
                if (lim.rlim_max == RLIM_INFINITY || cap < lim.rlim_max) lim.rlim_cur = cap;
                ::setrlimit(RLIMIT_AS, &lim);
            }
        }
        int code = 0;
        std::string message;
        try {
            work(out[1]);
        } catch (const InputError& e) {
            code = 3;  // file, field and message, one a line
            message = e.file() + '\n' + e.field() + '\n' + e.message();
        } catch (const std::exception& e) {
            code = 4;
            message = e.what();
        }
        if (code) {
            // After the payload marker, so the parent tells the two apart.
            const char marker = 0;
            (void)!::write(out[1], &marker, 1);
            (void)!::write(out[1], message.data(), message.size());
        }
        ::close(out[1]);
        ::_exit(code);
    }
    ::close(out[1]);
    std::vector<char> got;
    char buf[1 << 16];
    for (;;) {
        const ssize_t n = ::read(out[0], buf, sizeof buf);
        if (n > 0) got.insert(got.end(), buf, buf + n);
        else if (n == 0 || errno != EINTR) break;
    }
    ::close(out[0]);
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    if (WIFSIGNALED(status))
        throw InputError(file, "file", std::string("GDCM could not read it (it stopped with signal ") +
                                           std::to_string(WTERMSIG(status)) + ", " + strsignal(WTERMSIG(status)) + ")");
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 1;
    if (code == 0) return got;
    // The child's error follows its partial payload after a 0 byte: its
    // message is the text after the last 0.
    const auto zero = std::find(got.rbegin(), got.rend(), 0);
    std::string text(zero.base(), got.end());
    if (code == 3) {
        const size_t a = text.find('\n'), b = text.find('\n', a + 1);
        throw InputError(text.substr(0, a), text.substr(a + 1, b - a - 1), text.substr(b + 1));
    }
    throw InputError(file, "file", code == 4 ? "GDCM could not read it: " + text : "GDCM could not read it");
}

/// Header of one file, up to the pixel data; nothing when it is not DICOM
/// Part 10.
// The nested data set of item `index` (1-based) of sequence `tag` in ds, or null.
const gdcm::DataSet* sequenceItem(const gdcm::DataSet& ds, const gdcm::Tag& tag, size_t index) {
    if (!ds.FindDataElement(tag)) return nullptr;
    const auto sq = ds.GetDataElement(tag).GetValueAsSQ();
    if (!sq || sq->GetNumberOfItems() < index) return nullptr;
    return &sq->GetItem(index).GetNestedDataSet();
}

// A multi-frame file's frames as slices: the position of each from the
// Per-frame Functional Groups' Plane Position; the rescale from the frame's
// Pixel Value Transformation, else the shared one, else the file's.
std::vector<Slice> framesOf(const gdcm::File& f, const Slice& whole, uint32_t frames) {
    const gdcm::DataSet& ds = f.GetDataSet();
    const gdcm::Tag perFrame(0x5200, 0x9230), shared(0x5200, 0x9229), plane(0x0020, 0x9113), pixelValue(0x0028, 0x9145);
    auto rescale = [&](const gdcm::DataSet* group, Slice& s) {
        const gdcm::DataSet* t = group ? sequenceItem(*group, pixelValue, 1) : nullptr;
        if (!t) return false;
        gdcm::Attribute<0x0028, 0x1052> intercept;
        gdcm::Attribute<0x0028, 0x1053> slope;
        if (!t->FindDataElement(intercept.GetTag()) || !t->FindDataElement(slope.GetTag())) return false;
        intercept.SetFromDataElement(t->GetDataElement(intercept.GetTag()));
        slope.SetFromDataElement(t->GetDataElement(slope.GetTag()));
        s.intercept = intercept.GetValue();
        s.slope = slope.GetValue();
        return true;
    };
    const gdcm::DataSet* sharedGroup = sequenceItem(ds, shared, 1);
    std::vector<Slice> out;
    for (uint32_t i = 0; i < frames; ++i) {
        Slice s = whole;
        s.frame = i;
        s.frames = frames;
        const gdcm::DataSet* group = sequenceItem(ds, perFrame, i + 1);
        const gdcm::DataSet* pos = group ? sequenceItem(*group, plane, 1) : nullptr;
        gdcm::Attribute<0x0020, 0x0032> ipp;
        if (!pos || !pos->FindDataElement(ipp.GetTag()))
            throw InputError(whole.path, "PerFrameFunctionalGroupsSequence",
                             "frame " + std::to_string(i + 1) + " of " + std::to_string(frames) +
                                 " has no PlanePositionSequence/ImagePositionPatient");
        ipp.SetFromDataElement(pos->GetDataElement(ipp.GetTag()));
        for (int a = 0; a < 3; ++a) s.position[a] = ipp.GetValue(a);
        if (!rescale(group, s)) rescale(sharedGroup, s);
        out.push_back(s);
    }
    return out;
}

std::optional<std::pair<std::vector<Slice>, SeriesFormat>> readHeader(const std::string& path) {
    if (!Part10Walk(path).check()) return std::nullopt;
    // GDCM's parse of the header in a child first, where a damaged file can
    // only end the child (and a damaged length meets the child's memory
    // bound); then here, only when the child found an image header.
    const auto verdict = inChildProcess(path, [&](int fd) {
        gdcm::Reader probe;
        probe.SetFileName(path.c_str());
        char image = 0;
        if (probe.ReadUpToTag(gdcm::Tag(0x7fe0, 0x0010)) &&
            probe.GetFile().GetDataSet().FindDataElement(gdcm::Tag(0x0028, 0x0010))) {
            // Every GDCM call the parent makes below, first here (a fuzz
            // finding: GetSpacingValue asserts on a damaged enhanced file).
            const gdcm::File& pf = probe.GetFile();
            const auto dims = gdcm::ImageHelper::GetDimensionsValue(pf);
            gdcm::ImageHelper::GetPixelFormatValue(pf);
            gdcm::ImageHelper::GetDirectionCosinesValue(pf);
            gdcm::ImageHelper::GetSpacingValue(pf);
            gdcm::ImageHelper::GetOriginValue(pf);
            gdcm::ImageHelper::GetRescaleInterceptSlopeValue(pf);
            tagText(pf, 0x0020, 0x000e);
            // A multi-frame file's functional groups are walked here first
            // too (our own refusals come again in the parent, named).
            if (dims.size() > 2 && dims[2] > 1) try {
                    framesOf(probe.GetFile(), Slice{path}, dims[2]);
                } catch (const InputError&) {
                }
            image = 1;
        }
        if (::write(fd, &image, 1) != 1) throw IoError("cannot report on " + path);
    });
    if (verdict.size() != 1 || verdict[0] != 1) return std::nullopt;
    gdcm::Reader reader;
    reader.SetFileName(path.c_str());
    if (!reader.ReadUpToTag(gdcm::Tag(0x7fe0, 0x0010))) return std::nullopt;
    const gdcm::File& f = reader.GetFile();
    if (!f.GetDataSet().FindDataElement(gdcm::Tag(0x0028, 0x0010))) return std::nullopt;  // no Rows: not an image
    Slice s;
    s.path = path;
    SeriesFormat fmt;
    fmt.dims = gdcm::ImageHelper::GetDimensionsValue(f);
    fmt.pixel = gdcm::ImageHelper::GetPixelFormatValue(f);
    fmt.cosines = gdcm::ImageHelper::GetDirectionCosinesValue(f);
    fmt.spacing = gdcm::ImageHelper::GetSpacingValue(f);
    fmt.series = tagText(f, 0x0020, 0x000e);
    const auto origin = gdcm::ImageHelper::GetOriginValue(f);
    for (int a = 0; a < 3 && a < int(origin.size()); ++a) s.position[a] = origin[a];
    const auto is = gdcm::ImageHelper::GetRescaleInterceptSlopeValue(f);
    if (is.size() == 2) {
        s.intercept = is[0];
        s.slope = is[1];
    }
    const uint32_t frames = fmt.dims.size() > 2 ? fmt.dims[2] : 1;
    if (frames > 1) return std::make_pair(framesOf(f, s, frames), fmt);
    return std::make_pair(std::vector<Slice>{s}, fmt);
}

ValueType storedType(const gdcm::PixelFormat& p, const std::string& file) {
    if (p.GetSamplesPerPixel() != 1)
        throw InputError(file, "SamplesPerPixel", std::to_string(p.GetSamplesPerPixel()) +
                                                      " samples per pixel; svi reads one-channel (grey) images");
    const bool sign = p.GetPixelRepresentation() == 1;
    switch (p.GetBitsAllocated()) {
    case 8: return sign ? ValueType::I8 : ValueType::U8;
    case 16: return sign ? ValueType::I16 : ValueType::U16;
    case 32: return sign ? ValueType::I32 : ValueType::U32;
    default:
        throw InputError(file, "BitsAllocated", std::to_string(p.GetBitsAllocated()) + " bits allocated; svi reads 8, 16 and 32");
    }
}

class DicomSource : public SlabSource {
public:
    DicomSource(VolumeInfo info, std::vector<Slice> slices, ValueType stored, bool rescale)
        : info_(std::move(info)), slices_(std::move(slices)), stored_(stored), rescale_(rescale) {}

    const VolumeInfo& info() const override { return info_; }

    void readSlices(uint64_t count, std::span<std::byte> out) override {
        const size_t n = size_t(info_.dims[0]) * info_.dims[1];
        const size_t inBytes = bytesOf(stored_), outBytes = bytesOf(info_.type);
        std::vector<char> buf;
        for (uint64_t k = 0; k < count;) {
            // The run of slices from one file (the frames of a multi-frame
            // one, in slice order): decoded once in a child (see the top of
            // the file), which sends back those frames through a pipe.
            const Slice& s = slices_[slicesRead_ + k];
            uint64_t run = 1;
            while (k + run < count && slices_[slicesRead_ + k + run].path == s.path) ++run;
            std::vector<uint32_t> frames;
            for (uint64_t r = 0; r < run; ++r) frames.push_back(slices_[slicesRead_ + k + r].frame);
            const size_t frameBytes = n * inBytes;
            buf = inChildProcess(s.path, [&](int fd) {
                gdcm::ImageReader reader;
                reader.SetFileName(s.path.c_str());
                if (!reader.Read()) throw InputError(s.path, "PixelData", "cannot decode the pixel data");
                const gdcm::Image& image = reader.GetImage();
                if (image.GetBufferLength() != frameBytes * s.frames)
                    throw InputError(s.path, "PixelData", "decodes to " + std::to_string(image.GetBufferLength()) +
                                                              " bytes, " + std::to_string(s.frames) + " frame(s) need " +
                                                              std::to_string(frameBytes * s.frames));
                std::vector<char> pixels(image.GetBufferLength());
                if (!image.GetBuffer(pixels.data())) throw InputError(s.path, "PixelData", "cannot decode the pixel data");
                for (uint32_t f : frames)
                    for (size_t done = 0; done < frameBytes;) {
                        const ssize_t w = ::write(fd, pixels.data() + size_t(f) * frameBytes + done, frameBytes - done);
                        if (w < 0 && errno == EINTR) continue;
                        if (w <= 0) throw IoError("cannot send the pixels of " + s.path + " from the decoder");
                        done += size_t(w);
                    }
            });
            if (buf.size() != frameBytes * run)
                throw InputError(s.path, "PixelData", "decodes to " + std::to_string(buf.size()) + " bytes, " +
                                                          std::to_string(run) + " slice(s) need " +
                                                          std::to_string(frameBytes * run));
            for (uint64_t r = 0; r < run; ++r, ++k) {
                const Slice& sr = slices_[slicesRead_ + k];
                const std::byte* src = reinterpret_cast<const std::byte*>(buf.data()) + r * frameBytes;
                std::byte* dst = out.data() + k * n * outBytes;
                if (!rescale_) {
                    std::memcpy(dst, src, frameBytes);
                    continue;
                }
                for (size_t i = 0; i < n; ++i) {
                    const double v = valueAt(stored_, src, i) * sr.slope + sr.intercept;
                    if (info_.type == ValueType::I16) {
                        const int16_t t = int16_t(std::lround(v));
                        std::memcpy(dst + i * 2, &t, 2);
                    } else {
                        const float t = float(v);
                        std::memcpy(dst + i * 4, &t, 4);
                    }
                }
            }
        }
        slicesRead_ += count;
    }

private:
    VolumeInfo info_;
    std::vector<Slice> slices_;
    ValueType stored_;
    bool rescale_;
};

Vec3d cross(const Vec3d& a, const Vec3d& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

}  // namespace

namespace {

// The series in `files`. `path`: the folder or the first file, for the
// messages and the source's name; `folder`: files that are not DICOM images
// are left alone (a DICOMDIR, notes), else each must be one.
std::unique_ptr<SlabSource> openSeries(const std::string& path, const std::vector<std::string>& files, bool folder,
                                       const ImportOptions& opts) {
    // GDCM prints its guesses (a default PhotometricInterpretation, ...) on
    // stderr; what matters to a user comes back as an InputError instead.
    gdcm::Trace::WarningOff();
    const std::string holder = folder ? "the folder holds" : "the files hold";
    std::vector<Slice> slices;
    std::optional<SeriesFormat> first;
    std::map<std::string, int> series;
    for (const auto& file : files) {
        auto h = readHeader(file);
        if (!h) {
            if (!folder)
                throw InputError(file, "file", "not a readable DICOM image (svi reads DICOM Part 10 files: a 128-byte "
                                               "preamble, then \"DICM\")");
            continue;  // other files beside a series (DICOMDIR, notes) are left alone
        }
        auto& [fileSlices, fmt] = *h;
        series[fmt.series]++;
        if (!first) first = fmt;
        slices.insert(slices.end(), fileSlices.begin(), fileSlices.end());
        if (fmt.series != first->series) continue;  // refused below, with the count of each
        if (fmt.dims[0] != first->dims[0] || fmt.dims[1] != first->dims[1])
            throw InputError(file, "Rows", "slice size differs from " + slices.front().path + "'s");
        if (!(fmt.pixel == first->pixel))
            throw InputError(file, "BitsAllocated", "pixel format differs from " + slices.front().path + "'s");
        for (int c = 0; c < 6; ++c)
            if (std::abs(fmt.cosines[c] - first->cosines[c]) > 1e-4)
                throw InputError(file, "ImageOrientationPatient", "orientation differs from " + slices.front().path + "'s");
    }
    if (slices.empty()) throw InputError(path, "file", "the folder holds no DICOM images");
    if (series.size() > 1) {
        std::string list;
        for (const auto& [uid, count] : series) list += (list.empty() ? "" : ", ") + uid + " (" + std::to_string(count) + " files)";
        throw InputError(path, "SeriesInstanceUID", holder + " " + std::to_string(series.size()) + " series: " + list +
                                                        "; put each series in a folder of its own");
    }
    const ValueType stored = storedType(first->pixel, slices.front().path);

    // Sort along the normal; the k axis points from the first slice to the last.
    const Vec3d row{first->cosines[0], first->cosines[1], first->cosines[2]};
    const Vec3d col{first->cosines[3], first->cosines[4], first->cosines[5]};
    const Vec3d normal = cross(row, col);
    for (auto& s : slices) s.along = s.position[0] * normal[0] + s.position[1] * normal[1] + s.position[2] * normal[2];
    std::sort(slices.begin(), slices.end(), [](const Slice& a, const Slice& b) { return a.along < b.along; });
    double step = first->spacing.size() > 2 ? first->spacing[2] : 1;
    if (slices.size() > 1) {
        step = (slices.back().along - slices.front().along) / double(slices.size() - 1);
        for (size_t i = 1; i < slices.size(); ++i) {
            const double d = slices[i].along - slices[i - 1].along;
            if (d <= 1e-6 * std::max(1.0, std::abs(step)))
                throw InputError(slices[i].label(), "ImagePositionPatient", "lies where " + slices[i - 1].label() + " does");
            if (std::abs(d - step) > 1e-3 * step + 1e-4)
                throw InputError(slices[i].label(), "ImagePositionPatient",
                                 "slices are not evenly spaced (" + std::to_string(d) + " mm here, " + std::to_string(step) +
                                     " mm on average); svi stores regular grids");
        }
    }

    VolumeInfo info;
    info.dims = {first->dims[0], first->dims[1], slices.size()};
    info.sourcePath = path;
    info.sourceFormat = "dicom";
    info.worldFrame = "RAS";
    info.spacing = {first->spacing[0], first->spacing[1], step};
    const std::array<Vec3d, 3> lps{row, col, normal};  // sorted ascending along the normal
    for (int a = 0; a < 3; ++a) info.axes[a] = {-lps[a][0] + 0.0, -lps[a][1] + 0.0, lps[a][2] + 0.0};  // + 0.0: no -0
    info.origin = {-slices.front().position[0] + 0.0, -slices.front().position[1] + 0.0, slices.front().position[2]};

    // Rescale: int16 when exact and in range, else float32.
    bool rescale = false, integral = true;
    double lo = 0, hi = 0;
    const unsigned bitsStored = first->pixel.GetBitsStored() ? first->pixel.GetBitsStored() : first->pixel.GetBitsAllocated();
    const bool sign = first->pixel.GetPixelRepresentation() == 1;
    const double smin = sign ? -std::ldexp(1.0, int(bitsStored) - 1) : 0;
    const double smax = sign ? std::ldexp(1.0, int(bitsStored) - 1) - 1 : std::ldexp(1.0, int(bitsStored)) - 1;
    for (const auto& s : slices) {
        if (s.slope != 1 || s.intercept != 0) rescale = true;
        if (s.slope != std::floor(s.slope) || s.intercept != std::floor(s.intercept)) integral = false;
        const double a = smin * s.slope + s.intercept, b = smax * s.slope + s.intercept;
        lo = std::min({lo, a, b});
        hi = std::max({hi, a, b});
    }
    info.type = !rescale ? stored : (integral && lo >= -32768 && hi <= 32767) ? ValueType::I16 : ValueType::F32;
    checkedVolumeBytes(info.dims, info.type, path, "Rows");
    finishInfo(info, opts, path, "--spacing");
    return std::make_unique<DicomSource>(std::move(info), std::move(slices), stored, rescale);
}

}  // namespace

std::unique_ptr<SlabSource> openDicom(const std::string& path, const ImportOptions& opts) {
    if (!fs::is_directory(path)) return openSeries(path, {path}, false, opts);
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(path))
        if (e.is_regular_file()) files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    return openSeries(path, files, true, opts);
}

std::unique_ptr<SlabSource> openDicomFiles(const std::vector<std::string>& files, const ImportOptions& opts) {
    if (files.empty()) throw std::logic_error("openDicomFiles: no files");
    for (const auto& f : files)
        if (fs::is_directory(f)) throw InputError(f, "file", "a folder in a list of DICOM files; give the folder alone");
    return openSeries(files.front(), files, false, opts);
}

}  // namespace svi::sparse
