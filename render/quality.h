// `--quality auto`: no more model than the scene needs. For a technique's
// main speed-for-accuracy parameter (ea and phong: the ray step; pwi: its
// cache rays' step), probe renders of this scene and transfer function at a
// few values measure how the error falls against the technique's own finest
// setting (measureQuality); a model fitted to them gives the coarsest value
// predicted to reach a target (chooseQuality), so one measurement serves
// any number of targets. docs/bench.md shows the choices against the
// measured Pareto fronts.
#pragma once

#include <string>
#include <vector>

#include "render/renderer.h"

namespace svi::render {

struct QualityProbe {
    double value = 0, error = 0, seconds = 0;
};

/// What the probes measured, and the model fitted to them:
/// error(v) = C (v^p − r^p), r the reference value.
struct QualityFit {
    std::string parameter;        // the option it sets: "--step" or "--pwi-step"
    double referenceValue = 0;    // the finest setting the probes were measured against
    double finest = 0, coarsest = 0;  // the range a choice may take
    std::vector<QualityProbe> probes;
    double probeSeconds = 0;      // the probes' and the reference's frames and updates
    std::vector<float> reference; // the reference image (same frame settings)
    bool flat = false;            // every probe equals the reference (an empty image)
    double C = 0, p = 1, rmsLogResidual = 0;
};

struct QualityChoice {
    std::string parameter;
    double value = 0;            // the value chosen
    double predictedError = 0;   // the fit's error at that value
    std::string reason;          // one line: the fit and why this value
};

/// Whether `technique` has an automatic choice (ea, phong, pwi).
bool hasAutoQuality(const illumination::Technique& technique);

/// Sets the parameter `parameter` ("--step", "--pwi-step") of `fs` to `value`.
void applyQuality(FrameSettings& fs, const std::string& parameter, double value);

/// Renders the probes and the reference of `fs`'s technique on the volume
/// `r` holds and fits the model. Throws InputError naming --quality for a
/// technique without an automatic choice.
QualityFit measureQuality(Renderer& r, const FrameSettings& fs);

/// The coarsest value predicted to reach relative RMSE `targetError`
/// against the fit's reference. Throws InputError naming --error for a
/// target outside (0, 1).
QualityChoice chooseQuality(const QualityFit& fit, double targetError);

}  // namespace svi::render
