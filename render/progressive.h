// Progressive path tracing to a target error (`svi render --technique path
// --target-error E`). The path tracer is unbiased, so its error against the
// converged image is its noise, and the noise can be estimated from the
// image itself: batches of --spp samples, each with its own seed, are
// independent estimates of the same image; the spread between them gives
// each pixel's variance of their mean. Batches accumulate until the
// estimated relative error (relative RMSE over the colour channels, as
// render::relativeRmse) reaches the target or the samples reach a cap.
// Batch i uses seed + i: a seed gives the same image bit for bit.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "render/renderer.h"

namespace svi::render {

struct ProgressiveResult {
    FrameResult frame;            // the mean of the batches; samplesTotal and frameSeconds summed
    std::vector<float> variance;  // per pixel: the colour channels' variance of the mean, averaged
    double estimatedError = 0;    // sqrt(sum of variances) / sqrt(sum of squared means), colour channels
    uint32_t batches = 0, spp = 0;
    bool reached = false;         // the estimate is at most the target
};

/// At least kMinBatches batches (the spread of fewer says little), then
/// until the estimate reaches `targetError` or `maxSpp` samples per pixel.
/// `onBatch` sees the state after every batch from the second on.
constexpr uint32_t kMinBatches = 4;
ProgressiveResult renderProgressive(Renderer& renderer, const FrameSettings& settings, double targetError,
                                    uint32_t maxSpp, const std::function<void(const ProgressiveResult&)>& onBatch = {});

}  // namespace svi::render
