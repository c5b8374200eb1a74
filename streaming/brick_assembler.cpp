#include "streaming/brick_assembler.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <type_traits>

namespace svi::streaming {

namespace {
template <class T>
void convert(std::span<const std::byte> in, std::span<float> out) {
    for (size_t i = 0; i < out.size(); ++i) {
        T v;
        std::memcpy(&v, in.data() + i * sizeof(T), sizeof(T));
        out[i] = float(v);
    }
}
}  // namespace

void decodeVoxels(sparse::ValueType type, std::span<const std::byte> in, std::span<float> out) {
    sparse::withValueType(type, [&](auto tag) { convert<decltype(tag)>(in, out); });
}

BrickAssembler::BrickAssembler(HostCache& cache, AtlasEncoding encoding) : cache_(cache), encoding_(encoding) {}

namespace {

// Slot words hold their codes little-endian: U8 code i is byte i of the
// slot, U16 code i bytes 2i and 2i + 1 (atlas_format.h), so a slot is filled
// as a byte array.
static_assert(std::endian::native == std::endian::little, "atlas words are packed as little-endian bytes");

/// AtlasEncoding::encode for integer voxels when the encoding is a shift by
/// a whole number (scale 1: the u8, i8, u16 and i16 stores): round((v -
/// offset) / 1) is then exactly v - offset, so the clamp alone is the code.
template <class T>
struct ShiftCode {
    int64_t offset, maxCode;
    uint32_t operator()(T v) const { return uint32_t(std::clamp<int64_t>(int64_t(v) - offset, 0, maxCode)); }
};

/// ShiftCode when every value of T lands inside the code range (a u8 or i8
/// store in U8, a u16 or i16 store in U16), so the clamp never acts and the
/// loop over a row vectorises.
template <class T>
struct InRangeShiftCode {
    int32_t offset;
    uint32_t operator()(T v) const { return uint32_t(int32_t(v) - offset); }
};

/// Any other store: the encoding itself, voxel by voxel.
template <class T>
struct EncodeCode {
    const AtlasEncoding& encoding;
    uint32_t operator()(T v) const { return encoding.encode(double(v)); }
};

/// Writes the E^3 codes of a slot, x-row by x-row. Voxel x of a row is voxel
/// local[0][x] of brick nb[0][x] in the row's (y, z) row of bricks; the B
/// voxels between the two apron voxels are, except where the volume border
/// or a corrupt neighbour clamps them, the centre brick's row in order, and
/// are then encoded in one loop without lookups.
template <class T, class Word, class Code>
void encodeSlot(int B, const std::array<const std::byte*, 27>& bricks, const std::array<std::array<int, 258>, 3>& nb,
                const std::array<std::array<int, 258>, 3>& local, Code code, unsigned char* slot) {
    const int E = B + 2;
    bool straight = true;
    for (int x = 1; x <= B; ++x) straight = straight && nb[0][size_t(x)] == 1 && local[0][size_t(x)] == x - 1;
    // U8 codes are written into the slot directly (it is a byte array);
    // U16 codes through a row buffer, as the slot's words are not uint16_t.
    std::array<Word, 258> buffer;
    for (int z = 0; z < E; ++z)
        for (int y = 0; y < E; ++y) {
            const size_t first = (size_t(z) * size_t(E) + size_t(y)) * size_t(E);
            Word* row = nullptr;
            if constexpr (sizeof(Word) == 1) row = reinterpret_cast<Word*>(slot + first);
            else row = buffer.data();
            std::array<const T*, 3> src{};
            const size_t offset = size_t(B) * (size_t(local[1][size_t(y)]) + size_t(B) * size_t(local[2][size_t(z)]));
            for (int n = 0; n < 3; ++n)
                if (const std::byte* b = bricks[size_t(n + 3 * (nb[1][size_t(y)] + 3 * nb[2][size_t(z)]))])
                    src[size_t(n)] = reinterpret_cast<const T*>(b) + offset;
            auto at = [&](int x) { return Word(code(src[size_t(nb[0][size_t(x)])][local[0][size_t(x)]])); };
            if (straight) {
                row[0] = at(0);
                const T* centre = src[1];
                for (int i = 0; i < B; ++i) row[i + 1] = Word(code(centre[i]));
                row[E - 1] = at(E - 1);
            } else {
                for (int x = 0; x < E; ++x) row[x] = at(x);
            }
            if constexpr (sizeof(Word) != 1) std::memcpy(slot + first * sizeof(Word), row, size_t(E) * sizeof(Word));
        }
}

}  // namespace

template <class T>
void BrickAssembler::fill(const sparse::BrickKey&, const std::array<const std::byte*, 27>& bricks,
                          const std::array<std::array<int, 258>, 3>& nb, const std::array<std::array<int, 258>, 3>& local,
                          std::span<uint32_t> out) const {
    const int B = int(cache_.store().info().brickSize), E = B + 2;
    const size_t used = size_t(E) * size_t(E) * size_t(E) * encoding_.bytesPerVoxel();
    if (out.size() * 4 < used) throw std::logic_error("BrickAssembler: slot smaller than its voxels");
    auto* slot = reinterpret_cast<unsigned char*>(out.data());
    std::memset(slot + used, 0, out.size() * 4 - used);  // the words' padding after the last voxel
    auto write = [&](auto code) {
        if (encoding_.format == AtlasFormat::U8) encodeSlot<T, uint8_t>(B, bricks, nb, local, code, slot);
        else encodeSlot<T, uint16_t>(B, bricks, nb, local, code, slot);
    };
    if constexpr (std::is_integral_v<T> && sizeof(T) <= 4) {
        const double o = encoding_.offset;
        if (encoding_.scale == 1.0 && o == std::floor(o) && std::abs(o) < 0x1p52) {
            const int64_t offset = int64_t(o), maxCode = int64_t(encoding_.maxCode());
            using L = std::numeric_limits<T>;
            if constexpr (sizeof(T) <= 2) {
                if (int64_t(L::min()) - offset >= 0 && int64_t(L::max()) - offset <= maxCode) {
                    write(InRangeShiftCode<T>{int32_t(offset)});
                    return;
                }
            }
            write(ShiftCode<T>{offset, maxCode});
            return;
        }
    }
    write(EncodeCode<T>{encoding_});
}

bool BrickAssembler::assemble(const sparse::BrickKey& key, std::span<uint32_t> out) {
    const sparse::StoreInfo& info = cache_.store().info();
    const sparse::LevelInfo& lv = info.levels.at(key.level);
    const int B = int(info.brickSize), E = B + 2;
    if (E > 258) throw std::logic_error("BrickAssembler: brick size above 256");
    std::array<HostCache::Pin, 27> pins;
    pins[13] = cache_.get(key);
    if (!pins[13].ok()) return false;
    // Which neighbours exist and are readable; a missing or corrupt one is
    // replaced by clamping to this brick's edge, as at the volume border.
    std::array<std::array<bool, 3>, 3> usable{};
    for (int a = 0; a < 3; ++a) usable[a] = {true, true, true};
    const std::array<uint32_t, 3> kb{key.x, key.y, key.z};
    std::array<sparse::BrickKey, 26> neighbours;
    std::array<int, 26> at{};  // index into pins
    size_t count = 0;
    for (int z = 0; z < 3; ++z)
        for (int y = 0; y < 3; ++y)
            for (int x = 0; x < 3; ++x) {
                if (x == 1 && y == 1 && z == 1) continue;
                int64_t bx = int64_t(key.x) + x - 1, by = int64_t(key.y) + y - 1, bz = int64_t(key.z) + z - 1;
                if (bx < 0 || by < 0 || bz < 0 || bx >= lv.bricks[0] || by >= lv.bricks[1] || bz >= lv.bricks[2]) continue;
                neighbours[count] = {key.level, uint32_t(bx), uint32_t(by), uint32_t(bz)};
                at[count++] = x + 3 * (y + 3 * z);
            }
    // Neighbours not cached go to the loaders first: they read some while
    // this thread reads the others.
    cache_.prefetchNow(std::span(neighbours.data(), count));
    for (size_t i = 0; i < count; ++i) {
        const int x = at[i] % 3, y = at[i] / 3 % 3, z = at[i] / 9;
        auto& p = pins[size_t(at[i])];
        p = cache_.get(neighbours[i]);
        if (!p.ok()) {  // corrupt: clamp every axis along which it lies off-centre
            if (x != 1) usable[0][size_t(x)] = false;
            if (y != 1) usable[1][size_t(y)] = false;
            if (z != 1) usable[2][size_t(z)] = false;
        }
    }
    // Per axis and slot coordinate: which neighbour (0, 1, 2 for -1, 0, +1)
    // and which voxel inside it, after clamping to the level (and to this
    // brick where the neighbour is unusable).
    std::array<std::array<int, 258>, 3> nb{}, local{};
    for (int a = 0; a < 3; ++a) {
        int64_t dim = int64_t(lv.dims[a]);
        int64_t lo = usable[a][0] ? 0 : int64_t(kb[a]) * B;
        int64_t hi = usable[a][2] ? dim - 1 : std::min<int64_t>(dim - 1, int64_t(kb[a]) * B + B - 1);
        for (int i = 0; i < E; ++i) {
            int64_t g = std::clamp<int64_t>(int64_t(kb[a]) * B + i - 1, lo, hi);
            int64_t b = g / B;
            nb[a][size_t(i)] = int(b - int64_t(kb[a]) + 1);
            local[a][size_t(i)] = int(g - b * B);
        }
    }
    std::array<const std::byte*, 27> bricks{};
    for (size_t i = 0; i < 27; ++i) bricks[i] = pins[i].ok() ? pins[i].data().data() : nullptr;
    sparse::withValueType(info.type, [&](auto tag) { fill<decltype(tag)>(key, bricks, nb, local, out); });
    return true;
}

std::array<double, 2> BrickAssembler::neighbourhoodRange(const sparse::BrickKey& key) const {
    return streaming::neighbourhoodRange(cache_.store(), key);
}

std::array<double, 2> neighbourhoodRange(const sparse::Store& store_, const sparse::BrickKey& key) {
    const sparse::StoreInfo& info = store_.info();
    const sparse::LevelInfo& lv = info.levels.at(key.level);
    double lo = 1e300, hi = -1e300;
    for (int z = -1; z <= 1; ++z)
        for (int y = -1; y <= 1; ++y)
            for (int x = -1; x <= 1; ++x) {
                int64_t bx = int64_t(key.x) + x, by = int64_t(key.y) + y, bz = int64_t(key.z) + z;
                if (bx < 0 || by < 0 || bz < 0 || bx >= lv.bricks[0] || by >= lv.bricks[1] || bz >= lv.bricks[2]) continue;
                auto s = store_.stats({key.level, uint32_t(bx), uint32_t(by), uint32_t(bz)});
                double a = s ? s->min : info.background, b = s ? s->max : info.background;
                lo = std::min(lo, a);
                hi = std::max(hi, b);
            }
    return {lo, hi};
}

}  // namespace svi::streaming
