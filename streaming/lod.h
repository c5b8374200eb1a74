// Level-of-detail selection after Ljung et al. (2006), flat blocking: every
// level of the store is whole, and each region of the volume is rendered
// from one level, chosen per brick. The selection is a cut through the
// pyramid: start from the top brick(s) and greedily split the brick whose
// refinement buys the most quality per extra atlas slot, until the slots run
// out or nothing visible gains from refining.
//
// Quality gain of splitting brick k (level l) into its children (level l-1):
//   D(k) * F(k)
// D: transfer-function distortion, from the children's 32-bin histograms
//    (docs/store-format.md): the count-weighted variance of the TF-mapped,
//    opacity-weighted colour (r·a, g·a, b·a, a) over the values the finer
//    level holds. A brick the TF maps to one colour (transparent, uniformly
//    opaque, constant) gains nothing from refining.
// F: screen footprint: the pixels the brick covers, times min(1, s)^2 with s
//    the size of one level-l voxel in pixels (refining sub-pixel voxels buys
//    little). An eye inside the brick gives the whole image; a brick outside
//    the view cone gives 0 (refined last, only with slots to spare).
// Cost: visible children - 1 slots. Bricks whose neighbourhood the TF makes
// transparent are never selected (never loaded). With a tolerance, the
// splitting stops early, once what is left to gain is small: regions the
// transfer function maps to little variation, or that cover few pixels,
// stay coarse though the slots would hold them finer (--quality auto).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "sparse/store.h"

namespace svi::streaming {

struct LodView {
    std::array<double, 3> eye{0, 0, 0};  // world
    std::array<double, 3> forward{0, 0, 0};  // unit view direction; zero: every direction in view
    double halfDiagonalRadians = 0;  // perspective: half the image diagonal's field of view
    bool orthographic = false;
    double pixelsPerRadian = 0;  // perspective: image height / vertical field of view
    double pixelsPerWorld = 0;   // orthographic: image height / ortho height
    double imagePixels = 0;      // width * height: the most a brick can cover
    bool operator==(const LodView&) const = default;
};

struct LodRequest {
    uint32_t finestLevel = 0;  // never refine below (--level)
    uint64_t slots = 0;        // atlas slots the selected bricks may fill
    /// Transfer function: rgba at a data value, and its largest opacity over a range.
    std::function<std::array<double, 4>(double)> tf;
    std::function<double(double, double)> maxOpacity;
    std::optional<LodView> view;  // none: footprint 1 for every brick
    /// No more detail than the image needs: refining stops once the gains
    /// D·F of the cut's bricks that could still be split sum to at most
    /// this fraction of the top-level cut's (0: refine while slots last,
    /// bricks without gain last, ending at finestLevel everywhere).
    double tolerance = 0;
};

struct LodSelection {
    /// Per level-0 brick (x fastest): the selected level, or 0xFF (invisible).
    std::vector<uint8_t> targets;
    std::vector<sparse::BrickKey> bricks;     // the selected visible bricks
    std::vector<uint64_t> bricksPerLevel;     // of those, per level
    std::vector<uint64_t> regionsPerLevel;    // visible level-0 bricks rendered from each level
    uint64_t visibleFinest = 0;               // visible bricks at finestLevel (full quality)
    bool limitedByBudget = false;             // some brick with a gain stayed coarse for lack of slots
    double topGain = 0;        // summed gain of splitting the top-level cut's bricks
    double remainingGain = 0;  // the same for the selected cut (0 at finestLevel everywhere)
};

LodSelection selectLod(const sparse::Store& store, const LodRequest& request);

/// TF distortion of a histogram set (count-weighted variance of the
/// opacity-weighted TF colour over the bin centres); exposed for tests.
double tfDistortion(const std::vector<sparse::BrickStats>& bricks,
                    const std::function<std::array<double, 4>(double)>& tf);

}  // namespace svi::streaming
