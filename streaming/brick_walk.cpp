#include "streaming/brick_walk.h"

#include <algorithm>
#include <numeric>

#include "sparse/errors.h"

namespace svi::streaming {

struct NeighbourhoodBuilder {
    static void set(Neighbourhood& n, const sparse::BrickKey& key, uint32_t halo, uint32_t edge, std::span<float> v) {
        n.key_ = key;
        n.halo_ = halo;
        n.edge_ = edge;
        n.voxels_ = v;
    }
};

namespace {

bool inLevel(const sparse::LevelInfo& lv, int64_t x, int64_t y, int64_t z) {
    return x >= 0 && y >= 0 && z >= 0 && x < lv.bricks[0] && y < lv.bricks[1] && z < lv.bricks[2];
}

/// Decodes `key` with its halo into `out` (edge^3 floats); false when the
/// brick itself is corrupt.
bool gather(HostCache& cache, const sparse::BrickKey& key, uint32_t halo, std::span<float> out) {
    const sparse::StoreInfo& info = cache.store().info();
    const sparse::LevelInfo& lv = info.levels[key.level];
    const int64_t B = info.brickSize, E = B + 2 * int64_t(halo);
    std::array<HostCache::Pin, 27> pins;
    pins[13] = cache.get(key);
    if (!pins[13].ok()) return false;
    // A corrupt neighbour clamps its side like the volume border does.
    std::array<std::array<bool, 3>, 3> usable{};
    for (auto& u : usable) u = {true, true, true};
    const std::array<int64_t, 3> kb{key.x, key.y, key.z};
    for (int z = 0; z < 3; ++z)
        for (int y = 0; y < 3; ++y)
            for (int x = 0; x < 3; ++x) {
                if ((x == 1 && y == 1 && z == 1) || halo == 0) continue;
                const int64_t bx = kb[0] + x - 1, by = kb[1] + y - 1, bz = kb[2] + z - 1;
                if (!inLevel(lv, bx, by, bz)) continue;
                auto& p = pins[size_t(x + 3 * (y + 3 * z))];
                p = cache.get({key.level, uint32_t(bx), uint32_t(by), uint32_t(bz)});
                if (!p.ok()) {
                    if (x != 1) usable[0][size_t(x)] = false;
                    if (y != 1) usable[1][size_t(y)] = false;
                    if (z != 1) usable[2][size_t(z)] = false;
                }
            }
    // Per axis and halo coordinate: which neighbour (0..2) and which voxel in it.
    std::array<std::vector<int>, 3> nb, local;
    for (int a = 0; a < 3; ++a) {
        const int64_t dim = int64_t(lv.dims[size_t(a)]);
        const int64_t lo = usable[size_t(a)][0] ? 0 : kb[size_t(a)] * B;
        const int64_t hi = usable[size_t(a)][2] ? dim - 1 : std::min(dim - 1, kb[size_t(a)] * B + B - 1);
        nb[size_t(a)].resize(size_t(E));
        local[size_t(a)].resize(size_t(E));
        for (int64_t i = 0; i < E; ++i) {
            const int64_t g = std::clamp(kb[size_t(a)] * B + i - int64_t(halo), lo, hi);
            nb[size_t(a)][size_t(i)] = int(g / B - kb[size_t(a)] + 1);
            local[size_t(a)][size_t(i)] = int(g % B);
        }
    }
    size_t idx = 0;
    for (int64_t z = 0; z < E; ++z)
        for (int64_t y = 0; y < E; ++y)
            for (int64_t x = 0; x < E; ++x, ++idx) {
                const auto& p = pins[size_t(nb[0][size_t(x)] + 3 * (nb[1][size_t(y)] + 3 * nb[2][size_t(z)]))];
                const size_t i = size_t(local[0][size_t(x)]) +
                                 size_t(B) * (size_t(local[1][size_t(y)]) + size_t(B) * size_t(local[2][size_t(z)]));
                out[idx] = float(sparse::valueAt(info.type, p.data().data(), i));
            }
    return true;
}

}  // namespace

std::vector<sparse::BrickKey> walkOrder(const sparse::Store& store, const WalkOptions& o) {
    const sparse::StoreInfo& info = store.info();
    if (o.level >= info.levels.size())
        throw InputError(store.path(), "level", "walk of level " + std::to_string(o.level) + ", the store has " +
                                                    std::to_string(info.levels.size()));
    const sparse::LevelInfo& lv = info.levels[o.level];
    std::vector<sparse::BrickKey> keys;
    for (uint32_t z = 0; z < lv.bricks[2]; ++z)
        for (uint32_t y = 0; y < lv.bricks[1]; ++y)
            for (uint32_t x = 0; x < lv.bricks[0]; ++x) {
                const sparse::BrickKey k{o.level, x, y, z};
                if (o.filter ? o.filter(k) : store.stats(k).has_value()) keys.push_back(k);
            }
    std::function<double(const sparse::BrickKey&)> along = o.order;
    if (!along && o.direction) {
        const auto d = *o.direction;
        along = [d](const sparse::BrickKey& k) { return d[0] * k.x + d[1] * k.y + d[2] * k.z; };
    }
    if (along) {
        // Stable: ties keep storage order, so the walk is deterministic.
        std::vector<std::pair<double, sparse::BrickKey>> keyed;
        keyed.reserve(keys.size());
        for (const auto& k : keys) keyed.push_back({along(k), k});
        std::stable_sort(keyed.begin(), keyed.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        for (size_t i = 0; i < keys.size(); ++i) keys[i] = keyed[i].second;
    }
    return keys;
}

WalkStats walkBricks(HostCache& cache, MemoryBudget& ledger, const WalkOptions& o,
                     const std::function<void(const Neighbourhood&)>& visit) {
    const sparse::Store& store = cache.store();
    const uint32_t B = store.info().brickSize;
    if (o.halo > B)
        throw InputError(store.path(), "halo", std::to_string(o.halo) + " voxels, at most the brick size " + std::to_string(B));
    const auto keys = walkOrder(store, o);
    const uint32_t E = B + 2 * o.halo;
    const uint64_t bytes = uint64_t(E) * E * E * sizeof(float);
    auto held = ledger.reserve(bytes, "brick walk");
    if (!held)
        throw BudgetError("a brick walk with halo " + std::to_string(o.halo) + " needs " + sparse::formatBytes(bytes) +
                          ", the memory budget has " + sparse::formatBytes(ledger.available()) + " left");
    std::vector<float> buffer(size_t(E) * E * E);
    Neighbourhood n;
    WalkStats stats;
    for (size_t i = 0; i < keys.size(); ++i) {
        // The loaders read the next brick while this one is gathered and visited.
        if (i + 1 < keys.size()) cache.prefetch(keys[i + 1]);
        if (!gather(cache, keys[i], o.halo, buffer)) {
            stats.corrupt++;
            continue;
        }
        NeighbourhoodBuilder::set(n, keys[i], o.halo, E, buffer);
        visit(n);
        stats.visited++;
    }
    return stats;
}

}  // namespace svi::streaming
