#include "streaming/brick_assembler.h"

#include <algorithm>
#include <cstring>
#include <cmath>
#include <stdexcept>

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
    using sparse::ValueType;
    switch (type) {
    case ValueType::U8: convert<uint8_t>(in, out); break;
    case ValueType::I8: convert<int8_t>(in, out); break;
    case ValueType::U16: convert<uint16_t>(in, out); break;
    case ValueType::I16: convert<int16_t>(in, out); break;
    case ValueType::U32: convert<uint32_t>(in, out); break;
    case ValueType::I32: convert<int32_t>(in, out); break;
    case ValueType::F32: convert<float>(in, out); break;
    case ValueType::F64: convert<double>(in, out); break;
    }
}

BrickAssembler::BrickAssembler(HostCache& cache, AtlasEncoding encoding) : cache_(cache), encoding_(encoding) {}

template <class T>
void BrickAssembler::fill(const sparse::BrickKey&, const std::array<const std::byte*, 27>& bricks,
                          const std::array<std::array<int, 258>, 3>& nb, const std::array<std::array<int, 258>, 3>& local,
                          std::span<uint32_t> out) const {
    const int B = int(cache_.store().info().brickSize), E = B + 2;
    std::fill(out.begin(), out.end(), 0u);
    const bool u8 = encoding_.format == AtlasFormat::U8;
    size_t idx = 0;
    for (int z = 0; z < E; ++z)
        for (int y = 0; y < E; ++y)
            for (int x = 0; x < E; ++x, ++idx) {
                const std::byte* b = bricks[size_t(nb[0][x] + 3 * (nb[1][y] + 3 * nb[2][z]))];
                T v;
                std::memcpy(&v, b + sizeof(T) * (size_t(local[0][x]) + size_t(B) * (size_t(local[1][y]) + size_t(B) * size_t(local[2][z]))), sizeof(T));
                uint32_t q = encoding_.encode(double(v));
                if (u8) out[idx >> 2] |= q << ((idx & 3) * 8);
                else out[idx >> 1] |= q << ((idx & 1) * 16);
            }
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
    for (int z = 0; z < 3; ++z)
        for (int y = 0; y < 3; ++y)
            for (int x = 0; x < 3; ++x) {
                if (x == 1 && y == 1 && z == 1) continue;
                int64_t bx = int64_t(key.x) + x - 1, by = int64_t(key.y) + y - 1, bz = int64_t(key.z) + z - 1;
                if (bx < 0 || by < 0 || bz < 0 || bx >= lv.bricks[0] || by >= lv.bricks[1] || bz >= lv.bricks[2]) continue;
                auto& p = pins[size_t(x + 3 * (y + 3 * z))];
                p = cache_.get({key.level, uint32_t(bx), uint32_t(by), uint32_t(bz)});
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
    using sparse::ValueType;
    switch (info.type) {
    case ValueType::U8: fill<uint8_t>(key, bricks, nb, local, out); break;
    case ValueType::I8: fill<int8_t>(key, bricks, nb, local, out); break;
    case ValueType::U16: fill<uint16_t>(key, bricks, nb, local, out); break;
    case ValueType::I16: fill<int16_t>(key, bricks, nb, local, out); break;
    case ValueType::U32: fill<uint32_t>(key, bricks, nb, local, out); break;
    case ValueType::I32: fill<int32_t>(key, bricks, nb, local, out); break;
    case ValueType::F32: fill<float>(key, bricks, nb, local, out); break;
    case ValueType::F64: fill<double>(key, bricks, nb, local, out); break;
    }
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
