// Reading a box of one level out of the bricks that cover it.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "sparse/errors.h"
#include "sparse/number_list.h"
#include "sparse/store.h"

namespace svi::sparse {

namespace {

std::string text(const Region& r) {
    return std::to_string(r.origin[0]) + "," + std::to_string(r.origin[1]) + "," + std::to_string(r.origin[2]) + " + " +
           std::to_string(r.size[0]) + "x" + std::to_string(r.size[1]) + "x" + std::to_string(r.size[2]);
}

}  // namespace

void checkRegion(const StoreInfo& info, const Region& r, const std::string& file, const std::string& field) {
    if (r.level >= info.levels.size())
        throw InputError(file, "level", "level " + std::to_string(r.level) + " does not exist; the store has levels 0.." +
                                            std::to_string(info.levels.size() - 1));
    const Dims& d = info.levels[r.level].dims;
    for (int a = 0; a < 3; ++a) {
        if (r.size[a] == 0) throw InputError(file, field, "region " + text(r) + " is empty");
        if (r.origin[a] >= d[a] || r.size[a] > d[a] - r.origin[a])
            throw InputError(file, field, "region " + text(r) + " leaves level " + std::to_string(r.level) + " (" +
                                              std::to_string(d[0]) + "x" + std::to_string(d[1]) + "x" +
                                              std::to_string(d[2]) + " voxels)");
    }
}

Region wholeLevel(const StoreInfo& info, uint32_t level) {
    Region r;
    r.level = level;
    if (level < info.levels.size()) r.size = info.levels[level].dims;
    return r;
}

Region parseRegion(const StoreInfo& info, uint32_t level, const std::string& value, const std::string& option) {
    const auto v = parseNumbers<6>(value, option, "X,Y,Z,SX,SY,SZ");
    Region r;
    r.level = level;
    for (int a = 0; a < 6; ++a)
        if (!(v[a] >= 0 && v[a] <= 9.0e15 && v[a] == std::floor(v[a])))
            throw InputError("", option, "origin and size must be whole voxel counts >= 0, got '" + value + "'");
    for (int a = 0; a < 3; ++a) {
        r.origin[a] = uint64_t(v[a]);
        r.size[a] = uint64_t(v[a + 3]);
    }
    checkRegion(info, r, "", option);
    return r;
}

void readRegion(const Store& store, const Region& r, std::span<std::byte> out) {
    const StoreInfo& info = store.info();
    checkRegion(info, r, store.path(), "region");
    const size_t vb = bytesOf(info.type);
    if (out.size() != voxelCount(r.size) * vb)
        throw InputError(store.path(), "region", "output holds " + std::to_string(out.size()) + " bytes, the region " +
                                                     std::to_string(voxelCount(r.size) * vb));
    const uint64_t B = info.brickSize;
    std::vector<std::byte> brick(info.brickBytes());
    const Dims last{r.origin[0] + r.size[0] - 1, r.origin[1] + r.size[1] - 1, r.origin[2] + r.size[2] - 1};
    for (uint64_t bz = r.origin[2] / B; bz <= last[2] / B; ++bz)
        for (uint64_t by = r.origin[1] / B; by <= last[1] / B; ++by)
            for (uint64_t bx = r.origin[0] / B; bx <= last[0] / B; ++bx) {
                store.read(BrickKey{r.level, uint32_t(bx), uint32_t(by), uint32_t(bz)}, brick);
                // The part of the brick inside the region, in level voxels.
                const Dims lo{std::max(bx * B, r.origin[0]), std::max(by * B, r.origin[1]), std::max(bz * B, r.origin[2])};
                const Dims hi{std::min(bx * B + B - 1, last[0]), std::min(by * B + B - 1, last[1]),
                              std::min(bz * B + B - 1, last[2])};
                const size_t rowBytes = (hi[0] - lo[0] + 1) * vb;
                for (uint64_t z = lo[2]; z <= hi[2]; ++z)
                    for (uint64_t y = lo[1]; y <= hi[1]; ++y) {
                        const uint64_t src = (((z - bz * B) * B + (y - by * B)) * B + (lo[0] - bx * B)) * vb;
                        const uint64_t dst =
                            (((z - r.origin[2]) * r.size[1] + (y - r.origin[1])) * r.size[0] + (lo[0] - r.origin[0])) * vb;
                        std::memcpy(out.data() + dst, brick.data() + src, rowBytes);
                    }
            }
}

}  // namespace svi::sparse
