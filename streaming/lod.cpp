#include "streaming/lod.h"

#include <algorithm>
#include <cmath>
#include <queue>
#include <unordered_map>

#include "sparse/affine.h"
#include "streaming/brick_assembler.h"
#include "streaming/brick_pool.h"

namespace svi::streaming {

double tfDistortion(const std::vector<sparse::BrickStats>& bricks,
                    const std::function<std::array<double, 4>(double)>& tf) {
    double n = 0;
    std::array<double, 4> sum{}, sum2{};
    for (const auto& s : bricks)
        for (int b = 0; b < sparse::kHistogramBins; ++b) {
            const double c = s.histogram[size_t(b)];
            if (c == 0) continue;
            const double v = s.min + (s.max - s.min) * (b + 0.5) / sparse::kHistogramBins;
            auto rgba = tf(v);
            const std::array<double, 4> x{rgba[0] * rgba[3], rgba[1] * rgba[3], rgba[2] * rgba[3], rgba[3]};
            for (int i = 0; i < 4; ++i) {
                sum[size_t(i)] += c * x[size_t(i)];
                sum2[size_t(i)] += c * x[size_t(i)] * x[size_t(i)];
            }
            n += c;
        }
    if (n == 0) return 0;
    double var = 0;
    for (int i = 0; i < 4; ++i) var += std::max(0.0, sum2[size_t(i)] / n - (sum[size_t(i)] / n) * (sum[size_t(i)] / n));
    return var;
}

LodSelection selectLod(const sparse::Store& store, const LodRequest& rq) {
    const sparse::StoreInfo& info = store.info();
    const uint32_t top = uint32_t(info.levels.size() - 1);
    const uint32_t finest = std::min(rq.finestLevel, top);
    const auto& l0 = info.levels[0];
    const std::array<uint32_t, 3> pd{l0.bricks[0], l0.bricks[1], l0.bricks[2]};
    const uint32_t B = info.brickSize;

    auto visible = [&](const sparse::BrickKey& k) {
        auto r = neighbourhoodRange(store, k);
        return rq.maxOpacity(r[0], r[1]) > 0;
    };
    // What full quality shows: the finest level's visible bricks. A coarse
    // brick stands for its region only where the finest level is visible
    // there, so transparency is exactly that of the full-quality image and
    // a coarse brick over only transparent finest bricks is not loaded.
    const auto& lf = info.levels[finest];
    LodSelection sel;
    std::vector<char> finestVisible(size_t(lf.bricks[0]) * lf.bricks[1] * lf.bricks[2], 0);
    for (uint32_t z = 0; z < lf.bricks[2]; ++z)
        for (uint32_t y = 0; y < lf.bricks[1]; ++y)
            for (uint32_t x = 0; x < lf.bricks[0]; ++x) {
                const bool v = visible({finest, x, y, z});
                finestVisible[x + size_t(lf.bricks[0]) * (y + size_t(lf.bricks[1]) * z)] = v;
                sel.visibleFinest += v;
            }
    // A brick worth a slot: visible itself and over some visible finest brick.
    auto useful = [&](const sparse::BrickKey& k) {
        if (!visible(k)) return false;
        return sparse::coveredBricks(k, finest, lf.bricks).any([&](uint32_t x, uint32_t y, uint32_t z) {
            return bool(finestVisible[x + size_t(lf.bricks[0]) * (y + size_t(lf.bricks[1]) * z)]);
        });
    };
    auto children = [&](const sparse::BrickKey& k) {
        std::vector<sparse::BrickKey> c;
        const auto& lv = info.levels[k.level - 1];
        for (uint32_t dz = 0; dz < 2; ++dz)
            for (uint32_t dy = 0; dy < 2; ++dy)
                for (uint32_t dx = 0; dx < 2; ++dx) {
                    sparse::BrickKey ch{k.level - 1, 2 * k.x + dx, 2 * k.y + dy, 2 * k.z + dz};
                    if (ch.x < lv.bricks[0] && ch.y < lv.bricks[1] && ch.z < lv.bricks[2] && useful(ch)) c.push_back(ch);
                }
        return c;
    };
    const sparse::Mat3d toWorld = sparse::indexToWorldMatrix(info.axes, info.spacing);
    const sparse::Mat3d toIndex = sparse::inverse(toWorld);
    auto footprint = [&](const sparse::BrickKey& k) {
        if (!rq.view) return 1.0;
        const LodView& v = *rq.view;
        const double n = double(B) * double(1u << k.level);
        // The brick's cells in level-0 index space; in world a parallelepiped
        // (the volume's axes), bounded by the sphere through its farthest corner.
        sparse::Vec3d mid{}, half{};
        for (int a = 0; a < 3; ++a) {
            const double idx0 = std::array<uint32_t, 3>{k.x, k.y, k.z}[size_t(a)] * n;
            const double idx1 = std::min(idx0 + n, double(info.dims[size_t(a)]));
            mid[size_t(a)] = 0.5 * (idx0 + idx1) - 0.5;
            half[size_t(a)] = 0.5 * (idx1 - idx0);
        }
        const sparse::Vec3d cw = sparse::apply(toWorld, mid);
        double c[3];
        for (int a = 0; a < 3; ++a) c[a] = info.origin[size_t(a)] + cw[size_t(a)];
        double r2 = 0;
        for (int corner = 0; corner < 4; ++corner) {
            const sparse::Vec3d h{corner & 1 ? -half[0] : half[0], corner & 2 ? -half[1] : half[1], half[2]};
            const sparse::Vec3d w = sparse::apply(toWorld, h);
            r2 = std::max(r2, w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
        }
        const sparse::Vec3d eyeIdx = sparse::apply(toIndex, {v.eye[0] - info.origin[0], v.eye[1] - info.origin[1],
                                                             v.eye[2] - info.origin[2]});
        bool inside = true;
        for (int a = 0; a < 3; ++a)
            inside = inside && std::abs(eyeIdx[size_t(a)] - mid[size_t(a)]) <= half[size_t(a)];
        const double radius = std::sqrt(r2);
        const double voxel = std::max({info.spacing[0], info.spacing[1], info.spacing[2]}) * double(1u << k.level);
        double across, voxelPixels;
        if (v.orthographic) {
            across = 2 * radius * v.pixelsPerWorld;
            voxelPixels = voxel * v.pixelsPerWorld;
        } else {
            double d = 0;
            for (int a = 0; a < 3; ++a) d += (c[a] - v.eye[size_t(a)]) * (c[a] - v.eye[size_t(a)]);
            const double dc = std::sqrt(d);
            d = dc - radius;
            if (inside || d <= voxel) return v.imagePixels;  // at or in the brick: all of the image
            const double f2 = v.forward[0] * v.forward[0] + v.forward[1] * v.forward[1] + v.forward[2] * v.forward[2];
            if (f2 > 0 && v.halfDiagonalRadians > 0) {
                double cosA = 0;
                for (int a = 0; a < 3; ++a) cosA += (c[a] - v.eye[size_t(a)]) * v.forward[size_t(a)];
                const double angle = std::acos(std::clamp(cosA / (dc * std::sqrt(f2)), -1.0, 1.0));
                if (angle - std::asin(std::min(1.0, radius / dc)) > v.halfDiagonalRadians) return 0.0;  // out of view
            }
            across = 2 * radius / d * v.pixelsPerRadian;
            voxelPixels = voxel / d * v.pixelsPerRadian;
        }
        const double area = std::min(across * across, v.imagePixels);
        const double sub = std::min(1.0, voxelPixels);
        return area * sub * sub;
    };

    // Highest gain per slot first; bricks without gain after all others,
    // coarsest first, so a budget that holds everything ends at the finest
    // level everywhere (the image of the fully resident pool).
    struct Candidate {
        double priority, gain;
        uint32_t level;
        sparse::BrickKey key;
        bool operator<(const Candidate& o) const {
            return priority != o.priority ? priority < o.priority : level < o.level;
        }
    };
    std::priority_queue<Candidate> queue;
    double queued = 0, stuck = 0;  // gains in the queue; of bricks left for lack of slots
    std::vector<sparse::BrickKey> leaves;  // the cut; split bricks are removed lazily
    std::vector<char> split;               // parallel to leaves
    auto consider = [&](const sparse::BrickKey& k, size_t index) {
        if (k.level <= finest) return;
        auto ch = children(k);
        std::vector<sparse::BrickStats> stats;
        for (const auto& c : ch)
            if (auto s = store.stats(c)) stats.push_back(*s);
        if (ch.empty()) return;
        const double gain = tfDistortion(stats, rq.tf) * footprint(k);
        const double cost = std::max<double>(1e-3, double(ch.size()) - 1.0);
        (void)index;
        queue.push({gain > 0 ? gain / cost : 0.0, gain, k.level, k});
        queued += gain;
    };

    const auto& tl = info.levels[top];
    for (uint32_t z = 0; z < tl.bricks[2]; ++z)
        for (uint32_t y = 0; y < tl.bricks[1]; ++y)
            for (uint32_t x = 0; x < tl.bricks[0]; ++x) {
                sparse::BrickKey k{top, x, y, z};
                if (!useful(k)) continue;
                leaves.push_back(k);
                split.push_back(0);
            }
    std::unordered_map<uint64_t, size_t> where;
    for (size_t i = 0; i < leaves.size(); ++i) {
        where[brickKeyHash(leaves[i])] = i;
        consider(leaves[i], i);
    }
    sel.topGain = queued;
    uint64_t used = leaves.size();
    while (!queue.empty()) {
        if (rq.tolerance > 0 && queued + stuck <= rq.tolerance * sel.topGain) break;
        const Candidate c = queue.top();
        queue.pop();
        queued -= c.gain;
        auto ch = children(c.key);
        if (used - 1 + ch.size() > rq.slots) {
            sel.limitedByBudget = true;
            stuck += c.gain;
            continue;  // a brick with fewer children may still fit
        }
        split[where.at(brickKeyHash(c.key))] = 1;
        used = used - 1 + ch.size();
        for (const auto& k : ch) {
            where[brickKeyHash(k)] = leaves.size();
            leaves.push_back(k);
            split.push_back(0);
            consider(k, leaves.size() - 1);
        }
    }
    sel.remainingGain = std::max(0.0, queued + stuck);
    sel.targets.assign(size_t(pd[0]) * pd[1] * pd[2], BrickPool::kInvisible);
    sel.bricksPerLevel.assign(info.levels.size(), 0);
    sel.regionsPerLevel.assign(info.levels.size(), 0);
    for (size_t i = 0; i < leaves.size(); ++i) {
        if (split[i]) continue;
        const auto& k = leaves[i];
        uint64_t regions = 0;
        sparse::coveredBricks(k, 0, pd).forEach([&](uint32_t x, uint32_t y, uint32_t z) {
            const size_t f = (x >> finest) + size_t(lf.bricks[0]) * ((y >> finest) + size_t(lf.bricks[1]) * (z >> finest));
            if (!finestVisible[f]) return;
            sel.targets[x + size_t(pd[0]) * (y + size_t(pd[1]) * z)] = uint8_t(k.level);
            ++regions;
        });
        if (!regions) continue;
        sel.bricks.push_back(k);
        sel.bricksPerLevel[k.level]++;
        sel.regionsPerLevel[k.level] += regions;
    }
    return sel;
}

}  // namespace svi::streaming
