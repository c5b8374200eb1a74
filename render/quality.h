// `--quality auto`: no more model than the scene needs. For a technique's
// main speed-for-accuracy parameter (ea and phong: the ray step; pwi: its
// cache rays' step), probe renders of this scene and transfer function at a
// few values measure how the error falls against the technique's own finest
// setting; a power law fitted to them gives the coarsest value predicted to
// reach the target. docs/bench.md shows the choices against the measured
// Pareto fronts.
#pragma once

#include <string>
#include <vector>

#include "render/renderer.h"

namespace svi::render {

struct QualityProbe {
    double value = 0, error = 0, seconds = 0;
};

struct QualityChoice {
    std::string parameter;       // the option it sets: "--step" or "--pwi-step"
    double value = 0;            // the value chosen
    double predictedError = 0;   // the fit's error at that value
    double referenceValue = 0;   // the finest setting the probes were measured against
    std::vector<QualityProbe> probes;
    double probeSeconds = 0;     // the probes' and the reference's frames and updates
    std::vector<float> reference;  // the reference image (same frame settings)
    std::string reason;          // one line: the fit and why this value
};

/// Whether `technique` has an automatic choice (ea, phong, pwi).
bool hasAutoQuality(const illumination::Technique& technique);

/// Applies the parameter of `choice` (or `parameter` = value) to `fs`.
void applyQuality(FrameSettings& fs, const std::string& parameter, double value);

/// The coarsest value of the technique's parameter predicted to reach
/// relative RMSE `targetError` against its finest setting, on the volume
/// `r` holds. Throws InputError naming --quality for techniques without one,
/// --error for a target outside (0, 1).
QualityChoice chooseQuality(Renderer& r, const FrameSettings& fs, double targetError);

}  // namespace svi::render
