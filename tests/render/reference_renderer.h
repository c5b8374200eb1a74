// The CPU reference renderer: plain C++, double precision, the optical model
// of docs/rendering.md on a dense copy of level 0, with the same camera,
// the same per-pixel jitter and the same segment grid as the ray-cast shader,
// but no empty-space skipping, no early termination and no atlas (so no
// bricks, aprons or quantisation). The GPU image is checked against it.
#pragma once

#include <cstdint>
#include <vector>
#include <glm/vec3.hpp>

#include "render/renderer.h"
#include "render/transfer_function.h"
#include "sparse/store.h"

namespace svi::test {

struct DenseVolume {
    sparse::StoreInfo info;
    std::vector<double> voxels;  // level 0, x fastest
    double at(int64_t x, int64_t y, int64_t z) const;
    /// Trilinear at level-0 index position p, clamped to the voxel centres.
    double sample(double x, double y, double z) const;
};

/// Every level of a store, dense, read brick by brick.
struct DenseLevels {
    const sparse::StoreInfo* info = nullptr;
    std::vector<std::vector<double>> voxels;  // per level, x fastest

    explicit DenseLevels(const sparse::Store& store);
    /// Voxel of level m, coordinates clamped to the level.
    double at(uint32_t m, int64_t x, int64_t y, int64_t z) const;
    /// The field a slot of level m shows at level-0 index position p:
    /// trilinear, clamped to the level's voxel centres (the sampling rule of
    /// sampleResident in shaders/common.glsl).
    double field(uint32_t m, const glm::dvec3& p) const;
};

DenseVolume loadDense(const sparse::Store& store);

/// Premultiplied RGBA per pixel (alpha = 1 - T), row 0 at the top.
std::vector<double> renderReference(const DenseVolume& volume, const render::TransferFunction& tf,
                                    const render::FrameSettings& settings);

/// The jitter hash of shaders/common.glsl.
double jitter(uint32_t x, uint32_t y);

struct ImageError {
    double relativeRmse = 0;  // sqrt(sum (a-r)^2) / sqrt(sum r^2) over all channels
    double maxAbs = 0;
    bool finite = true;
};
ImageError compare(const std::vector<float>& actual, const std::vector<double>& reference);

/// Writes actual, reference and |difference| (x 10) as EXR into a folder
/// named after the test below the temp directory; returns the folder.
std::string writeFailureImages(const std::string& testName, uint32_t w, uint32_t h, const std::vector<float>& actual,
                               const std::vector<double>& reference);

}  // namespace svi::test
