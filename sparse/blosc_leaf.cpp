// Blosc 1 frames as blosc_compress_ctx writes them for one block with byte
// shuffle: a 16-byte header, the block's start offset, then the block split
// into one stream per byte of the type (Blosc's default split mode splits
// whenever the type has at most 16 bytes and the block 128 values or more),
// each stream as its compressed size and its LZ4 data, or its shuffled bytes
// when LZ4 does not make it smaller. When the frame cannot fit the room Blosc
// gives it, it holds the values as they are, flagged "memcpyed".
#include "sparse/blosc_leaf.h"

#define LZ4_STATIC_LINKING_ONLY  // LZ4_compress_fast_extState_fastReset
#include <lz4.h>

#include <cstring>
#include <new>
#include <stdexcept>

namespace svi::sparse::format {

namespace {

constexpr size_t kHeader = 16;              // BLOSC_MIN_HEADER_LENGTH, also BLOSC_MAX_OVERHEAD
constexpr uint8_t kVersionFormat = 2;       // BLOSC_VERSION_FORMAT
constexpr uint8_t kLz4VersionFormat = 1;    // BLOSC_LZ4_VERSION_FORMAT
constexpr uint8_t kDoShuffle = 0x1;         // BLOSC_DOSHUFFLE
constexpr uint8_t kMemcpyed = 0x2;          // BLOSC_MEMCPYED
constexpr uint8_t kLz4Code = 1 << 5;        // BLOSC_LZ4_FORMAT in the top three bits
constexpr int kAcceleration = 1;            // Blosc's LZ4 acceleration at clevel 9: 10 - 9
constexpr int8_t kAllValues = 6;            // io::NO_MASK_AND_ALL_VALS
constexpr size_t kMinimumValues = 128;      // Blosc splits blocks of this many values or more (MIN_BUFFERSIZE)
constexpr size_t kMaxSplits = 16;           // ... of types of at most this many bytes (MAX_SPLITS)

void put32(char* p, uint32_t v) { std::memcpy(p, &v, 4); }  // Blosc is little-endian, as are our targets

/// Blosc's unshuffle: byte b of value e comes from b * count + e.
void unshuffle(const uint8_t* planes, uint8_t* out, size_t typesize, size_t count) {
    for (size_t e = 0; e < count; ++e)
        for (size_t b = 0; b < typesize; ++b) out[e * typesize + b] = planes[b * count + e];
}

bool constant(const uint8_t* p, size_t n) {
    uint8_t differs = 0;
    for (size_t i = 1; i < n; ++i) differs |= uint8_t(p[i] ^ p[0]);  // no early exit: it vectorizes
    return differs == 0;
}

}  // namespace

BloscLeafEncoder::BloscLeafEncoder() : lz4State_(::operator new(size_t(LZ4_sizeofState()))) {
    // Cleared once here; fastReset then clears it only when its offsets run
    // out (every ~128 leaves), where LZ4_compress_fast_extState clears all
    // 16 KiB for every stream. Both compress a stream to the same bytes:
    // entries left from earlier streams lie below the current offset, which
    // LZ4 treats as no match, as it does an empty entry.
    LZ4_initStream(lz4State_, size_t(LZ4_sizeofState()));
}

BloscLeafEncoder::~BloscLeafEncoder() { ::operator delete(lz4State_); }

size_t BloscLeafEncoder::bound(size_t bytes) { return 1 + 8 + kHeader + bytes; }

void BloscLeafEncoder::append(std::string& out, const uint8_t* planes, size_t typesize, size_t count) {
    const size_t nbytes = typesize * count;
    if (typesize < 2 || typesize > kMaxSplits || count < kMinimumValues || nbytes > size_t(INT32_MAX) - kHeader)
        throw std::logic_error("BloscLeafEncoder: " + std::to_string(count) + " values of " + std::to_string(typesize) +
                               " bytes are outside the split frames it encodes");
    // Built in scratch space and appended: growing `out` by the bound first
    // would zero-fill it, bytes that are overwritten or dropped.
    if (frame_.size() < bound(nbytes)) frame_.resize(bound(nbytes));
    char* p = frame_.data();
    p[0] = char(kAllValues);
    char* frame = p + 1 + 8;

    // io::bloscToStream gives Blosc nbytes + 16 bytes of room.
    const size_t room = nbytes + kHeader;
    size_t used = kHeader + 4;  // the header and the one block's start offset
    bool fits = true;
    for (size_t b = 0; b < typesize && fits; ++b) {
        const uint8_t* stream = planes + b * count;
        used += 4;  // the stream's size word
        const size_t maxout = std::min(count, room >= used ? room - used : 0);
        if (maxout == 0) { fits = false; break; }
        int n;
        if (constant(stream, count)) {
            // LZ4's output for a run does not depend on the room left as long
            // as it fits, so one compression serves every leaf.
            std::string& cached = constantStreams_[stream[0]];
            if (cached.empty()) {
                cached.resize(count);
                const int c = LZ4_compress_fast_extState_fastReset(lz4State_, reinterpret_cast<const char*>(stream), cached.data(),
                                                         int(count), int(count), kAcceleration);
                cached.resize(c > 0 && size_t(c) < count ? size_t(c) : 0);
            }
            n = !cached.empty() && cached.size() <= maxout ? int(cached.size()) : 0;
            if (n) std::memcpy(frame + used, cached.data(), cached.size());
        } else {
            n = LZ4_compress_fast_extState_fastReset(lz4State_, reinterpret_cast<const char*>(stream), frame + used, int(count),
                                           int(maxout), kAcceleration);
        }
        if (n == 0 || size_t(n) == count) {  // LZ4 did not help: the stream's bytes as they are
            if (used + count > room) { fits = false; break; }
            std::memcpy(frame + used, stream, count);
            n = int(count);
        }
        put32(frame + used - 4, uint32_t(n));
        used += size_t(n);
    }
    uint8_t flags = kDoShuffle | kLz4Code;
    if (fits) {
        put32(frame + kHeader, uint32_t(kHeader + 4));
    } else {
        flags |= kMemcpyed;  // Blosc's last resort: the values unshuffled after the header
        used = kHeader + nbytes;
        values_.resize(nbytes);
        unshuffle(planes, reinterpret_cast<uint8_t*>(values_.data()), typesize, count);
        std::memcpy(frame + kHeader, values_.data(), nbytes);
    }
    frame[0] = char(kVersionFormat);
    frame[1] = char(kLz4VersionFormat);
    frame[2] = char(flags);
    frame[3] = char(typesize);
    put32(frame + 4, uint32_t(nbytes));
    put32(frame + 8, uint32_t(nbytes));  // blocksize: the whole buffer
    put32(frame + 12, uint32_t(used));
    const int64_t size = int64_t(used);
    std::memcpy(p + 1, &size, 8);
    out.append(p, 1 + 8 + used);
}

}  // namespace svi::sparse::format
