// Private to sparse/: a leaf's values encoded as OpenVDB writes them, without
// OpenVDB's per-leaf overhead.
//
// OpenVDB compresses every 8^3 leaf on its own (io::bloscToStream), and each
// call builds a Blosc context and an LZ4 state and allocates two buffers: for
// a 2 KiB leaf that costs more than the compression. The writer instead
// encodes leaves here, into buffers it reuses, producing the same bytes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace svi::sparse::format {

/// Scratch space of one encoding thread: an LZ4 state, and the compressed
/// form of constant streams (the high bytes of widened integers), which
/// LZ4 would otherwise compress again for every leaf.
class BloscLeafEncoder {
public:
    BloscLeafEncoder();
    ~BloscLeafEncoder();
    BloscLeafEncoder(const BloscLeafEncoder&) = delete;
    BloscLeafEncoder& operator=(const BloscLeafEncoder&) = delete;

    /// Appends what io::writeCompressedValues writes for `count` values of
    /// `typesize` bytes (2 to 16, count >= 128) under COMPRESS_BLOSC without
    /// COMPRESS_ACTIVE_MASK: the metadata byte (all values follow), the Int64
    /// byte count and the frame blosc_compress_ctx(9, byte shuffle, typesize,
    /// ..., "lz4", one block, 1 thread) produces, byte for byte
    /// (tests/sparse/test_blosc_leaf.cpp checks it against the library).
    /// `planes`: the values byte-shuffled as Blosc does, byte b of value e at
    /// b * count + e; the caller builds them straight from its own layout.
    void append(std::string& out, const uint8_t* planes, size_t typesize, size_t count);

    /// Most bytes append() adds for `bytes` bytes of values.
    static size_t bound(size_t bytes);

private:
    void* lz4State_;
    std::string frame_;                 // the encoded leaf, before it is appended
    std::string values_;                // unshuffled, for Blosc's memcpy frame
    std::string constantStreams_[256];  // LZ4 output for a stream of one repeated byte, as met
};

}  // namespace svi::sparse::format
