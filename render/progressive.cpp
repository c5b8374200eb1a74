#include "render/progressive.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace svi::render {

ProgressiveResult renderProgressive(Renderer& renderer, const FrameSettings& settings, double targetError,
                                    uint32_t maxSpp, const std::function<void(const ProgressiveResult&)>& onBatch) {
    if (settings.technique->name() != "path") throw std::logic_error("renderProgressive: path only");
    ProgressiveResult out;
    std::vector<double> sum, sumSq;  // per pixel and channel, over batches
    const uint32_t batch = settings.params.path.spp;
    FrameSettings fs = settings;
    for (;;) {
        fs.params.path.seed = settings.params.path.seed + out.batches;
        FrameResult f = renderer.render(fs);
        if (sum.empty()) {
            sum.assign(f.rgba.size(), 0);
            sumSq.assign(f.rgba.size(), 0);
            out.frame = f;  // the frame's description; its image and counts are replaced below
            out.frame.samplesTotal = 0;
            out.frame.frameSeconds = 0;
            out.frame.updateSeconds = 0;
        }
        for (size_t i = 0; i < f.rgba.size(); ++i) {
            sum[i] += f.rgba[i];
            sumSq[i] += double(f.rgba[i]) * f.rgba[i];
        }
        if (out.batches > 0)
            for (size_t i = 0; i < f.samples.size() && i < out.frame.samples.size(); ++i) out.frame.samples[i] += f.samples[i];
        out.frame.samplesTotal += f.samplesTotal;
        out.frame.frameSeconds += f.frameSeconds;
        out.frame.updateSeconds += f.updateSeconds;
        out.batches++;
        out.spp = out.batches * batch;
        if (out.batches < 2) continue;

        // The variance of the mean of B batches: the batches' sample
        // variance over B.
        const double B = out.batches;
        const size_t pixels = sum.size() / 4;
        out.variance.assign(pixels, 0);
        double var = 0, signal = 0;
        for (size_t p = 0; p < pixels; ++p) {
            double v = 0;
            for (int c = 0; c < 3; ++c) {
                const double m = sum[p * 4 + c] / B;
                v += std::max(0.0, sumSq[p * 4 + c] / B - m * m) * B / (B - 1) / B;
                signal += m * m;
            }
            var += v;
            out.variance[p] = float(v / 3);
        }
        out.estimatedError = signal > 0 ? std::sqrt(var / signal) : 0;
        out.reached = out.estimatedError <= targetError;
        if (onBatch) onBatch(out);
        if (out.batches >= kMinBatches && (out.reached || out.spp + batch > maxSpp)) break;
    }
    out.frame.rgba.resize(sum.size());
    for (size_t i = 0; i < sum.size(); ++i) out.frame.rgba[i] = float(sum[i] / out.batches);
    return out;
}

}  // namespace svi::render
