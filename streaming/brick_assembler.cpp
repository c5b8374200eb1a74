#include "streaming/brick_assembler.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>

#include "streaming/brick_pool.h"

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

BrickAssembler::BrickAssembler(const sparse::Store& store, AtlasEncoding encoding, size_t cacheBricks)
    : store_(store), encoding_(encoding), capacity_(std::max<size_t>(cacheBricks, 27)),
      scratch_(store.info().brickBytes()) {}

const std::vector<float>& BrickAssembler::brick(uint32_t level, uint32_t x, uint32_t y, uint32_t z) {
    sparse::BrickKey key{level, x, y, z};
    uint64_t h = brickKeyHash(key);
    if (auto it = cache_.find(h); it != cache_.end()) {
        lru_.splice(lru_.begin(), lru_, it->second.pos);
        return it->second.voxels;
    }
    if (cache_.size() >= capacity_) {
        cache_.erase(lru_.back());
        lru_.pop_back();
    }
    uint32_t B = store_.info().brickSize;
    std::vector<float> voxels(size_t(B) * B * B);
    store_.read(key, scratch_);
    decodeVoxels(store_.info().type, scratch_, voxels);
    ++decoded_;
    lru_.push_front(h);
    return cache_.emplace(h, Entry{std::move(voxels), lru_.begin()}).first->second.voxels;
}

void BrickAssembler::assemble(const sparse::BrickKey& key, std::span<uint32_t> out) {
    const sparse::StoreInfo& info = store_.info();
    const sparse::LevelInfo& lv = info.levels.at(key.level);
    const int B = int(info.brickSize), E = B + 2;
    // Per axis and slot coordinate: which neighbour (0, 1, 2 for -1, 0, +1)
    // and which voxel inside it, after clamping to the level.
    std::array<std::array<int, 258>, 3> nb{}, local{};
    if (E > 258) throw std::logic_error("BrickAssembler: brick size above 256");
    const std::array<uint32_t, 3> kb{key.x, key.y, key.z};
    for (int a = 0; a < 3; ++a) {
        int64_t dim = int64_t(lv.dims[a]);
        for (int i = 0; i < E; ++i) {
            int64_t g = std::clamp<int64_t>(int64_t(kb[a]) * B + i - 1, 0, dim - 1);
            int64_t b = g / B;
            nb[a][i] = int(b - int64_t(kb[a]) + 1);
            local[a][i] = int(g - b * B);
        }
    }
    std::array<const std::vector<float>*, 27> bricks{};
    for (int z = 0; z < 3; ++z)
        for (int y = 0; y < 3; ++y)
            for (int x = 0; x < 3; ++x) {
                int64_t bx = int64_t(key.x) + x - 1, by = int64_t(key.y) + y - 1, bz = int64_t(key.z) + z - 1;
                if (bx < 0 || by < 0 || bz < 0 || bx >= lv.bricks[0] || by >= lv.bricks[1] || bz >= lv.bricks[2]) continue;
                bool used = false;  // only neighbours some slot voxel maps to
                for (int i = 0; i < E && !used; ++i) used = nb[0][i] == x;
                bool usedY = false, usedZ = false;
                for (int i = 0; i < E; ++i) { usedY |= nb[1][i] == y; usedZ |= nb[2][i] == z; }
                if (used && usedY && usedZ) bricks[x + 3 * (y + 3 * z)] = &brick(key.level, uint32_t(bx), uint32_t(by), uint32_t(bz));
            }
    std::fill(out.begin(), out.end(), 0u);
    const bool u8 = encoding_.format == AtlasFormat::U8;
    size_t idx = 0;
    for (int z = 0; z < E; ++z)
        for (int y = 0; y < E; ++y) {
            for (int x = 0; x < E; ++x, ++idx) {
                const std::vector<float>* b = bricks[nb[0][x] + 3 * (nb[1][y] + 3 * nb[2][z])];
                float v = (*b)[size_t(local[0][x]) + size_t(B) * (size_t(local[1][y]) + size_t(B) * size_t(local[2][z]))];
                uint32_t q = encoding_.encode(v);
                if (u8) out[idx >> 2] |= q << ((idx & 3) * 8);
                else out[idx >> 1] |= q << ((idx & 1) * 16);
            }
        }
}

std::array<double, 2> BrickAssembler::neighbourhoodRange(const sparse::BrickKey& key) const {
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
