// The writer's leaf encoder against the library it stands in for: for each
// kind of leaf the store writes (integers widened from 8 and 16 bits, floats,
// 64-bit values, constant, incompressible), the bytes equal what OpenVDB's
// io::bloscToStream gets from blosc_compress_ctx, and Blosc decodes them back
// to the values.
#include <blosc.h>
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "sparse/blosc_leaf.h"

namespace {

using svi::sparse::format::BloscLeafEncoder;

/// What io::writeCompressedValues writes for a leaf without mask compression.
std::string libraryBytes(const void* values, size_t typesize, size_t count) {
    const size_t nbytes = typesize * count;
    std::vector<char> frame(nbytes + BLOSC_MAX_OVERHEAD);
    const int n = blosc_compress_ctx(9, 1, typesize, nbytes, values, frame.data(), frame.size(), "lz4", nbytes, 1);
    EXPECT_GT(n, 0);
    std::string out(1, char(6));  // NO_MASK_AND_ALL_VALS
    const int64_t size = n;
    out.append(reinterpret_cast<const char*>(&size), 8);
    out.append(frame.data(), size_t(n));
    return out;
}

template <class V> void expectSameAsBlosc(BloscLeafEncoder& enc, const std::vector<V>& values, const char* what) {
    // Blosc's byte shuffle, by its definition: byte b of value e at b * count + e.
    std::vector<uint8_t> planes(values.size() * sizeof(V));
    for (size_t e = 0; e < values.size(); ++e)
        for (size_t b = 0; b < sizeof(V); ++b)
            planes[b * values.size() + e] = reinterpret_cast<const uint8_t*>(values.data())[e * sizeof(V) + b];
    std::string ours = "prefix";  // append() must leave what is there
    enc.append(ours, planes.data(), sizeof(V), values.size());
    // Twice: the second time from the encoder's cache of constant streams.
    std::string again;
    enc.append(again, planes.data(), sizeof(V), values.size());
    EXPECT_EQ(again, ours.substr(6)) << what;
    ASSERT_EQ(ours.substr(0, 6), "prefix") << what;
    ours.erase(0, 6);
    EXPECT_EQ(ours, libraryBytes(values.data(), sizeof(V), values.size())) << what;
    EXPECT_LE(ours.size(), BloscLeafEncoder::bound(values.size() * sizeof(V))) << what;

    std::vector<V> back(values.size());
    const int n = blosc_decompress_ctx(ours.data() + 9, back.data(), back.size() * sizeof(V), 1);
    ASSERT_EQ(n, int(back.size() * sizeof(V))) << what;
    EXPECT_EQ(back, values) << what;
}

/// The kinds of leaf the store writes, variant `seed` of each.
struct Leaves {
    std::vector<int32_t> u8, i16, zeros, constant, noise;
    std::vector<float> smooth, floatNoise;
    std::vector<int64_t> u32;
    std::vector<double> ramp;
    explicit Leaves(uint32_t seed)
        : u8(512), i16(512), zeros(512, 0), constant(512, -3 - int32_t(seed % 5)), noise(512), smooth(512),
          floatNoise(512), u32(512), ramp(512) {
        std::mt19937 rng(7 + seed);
        for (int i = 0; i < 512; ++i) {
            u8[i] = int32_t((i * 7 + (i >> 6) * 13 + int(seed) * (i >> 5)) & 0xFF);
            i16[i] = int32_t(int16_t(i * 97 - 20000 + int(seed)));
            noise[i] = int32_t(rng());
            smooth[i] = 0.25f * float(i % 64) + 0.01f * float(i / 64) + float(seed);
            floatNoise[i] = std::bit_cast<float>(uint32_t(rng() & 0x7F7FFFFFu));
            u32[i] = int64_t(uint32_t(rng()) >> (i % 8));
            ramp[i] = 1e-3 * i * (1 + seed);
        }
    }
    void expectEach(BloscLeafEncoder& enc) const {
        expectSameAsBlosc(enc, u8, "u8 widened to int32");
        expectSameAsBlosc(enc, i16, "i16 widened to int32");
        expectSameAsBlosc(enc, zeros, "all zero");
        expectSameAsBlosc(enc, constant, "constant negative");
        expectSameAsBlosc(enc, noise, "incompressible int32 (Blosc's memcpy frame)");
        expectSameAsBlosc(enc, smooth, "float");
        expectSameAsBlosc(enc, floatNoise, "incompressible float");
        expectSameAsBlosc(enc, u32, "u32 widened to int64");
        expectSameAsBlosc(enc, ramp, "double");
    }
};

TEST(BloscLeaf, EqualsTheLibrarysFramesForEveryKindOfLeaf) {
    BloscLeafEncoder enc;
    Leaves(0).expectEach(enc);
}

// The encoder keeps its LZ4 state from leaf to leaf and clears it only when
// its offsets run out: many leaves through one encoder (past several such
// clears) still compress as each would alone.
TEST(BloscLeaf, OneEncoderForManyLeavesEqualsTheLibrary) {
    BloscLeafEncoder enc;
    for (uint32_t seed = 0; seed < 60; ++seed) Leaves(seed).expectEach(enc);
}

TEST(BloscLeaf, RefusesBuffersBloscWouldNotCompress) {
    BloscLeafEncoder enc;
    std::string out;
    uint8_t few[16] = {};
    EXPECT_THROW(enc.append(out, few, 4, 4), std::logic_error);
}

}  // namespace
