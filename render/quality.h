// `--quality auto`: no more model than the scene needs. Each technique with
// an automatic choice has one to three knobs, the parameters that trade its
// speed for its accuracy most (ea and phong: the ray step; pwi: its cache
// rays' step; lao: the directions and the AO step; sh: the texel spacing of
// its cache, the band count and the directions; path: the samples per
// pixel). Probe renders of this scene and transfer function, one knob moved
// at a time from the technique's finest setting, measure how the error
// against that setting grows and how the time falls (measureQuality; path,
// unbiased, measures its noise from two seeds instead). A model fitted to
// them predicts the error and the time of every combination, so one
// measurement serves any number of targets: the fastest setting predicted
// to reach an error (chooseQuality), or the most accurate predicted to fit
// a time (chooseQualityForTime). The techniques but path also have a
// level-of-detail knob: a cut through the store's levels per region
// (streaming::selectLod: the per-brick histograms under the transfer
// function and the screen footprints say where detail shows).
// docs/bench.md shows the choices against the measured Pareto fronts.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "render/renderer.h"

namespace svi::render {

struct QualityProbe {
    double value = 0, error = 0, seconds = 0;
    uint64_t bricks = 0;  // resident in the pool
};

/// One knob's probes and its error model, in its "coarseness" x (the value,
/// or 1 / value where more is finer: directions, bands):
/// error(x) = C (x^p − r^p), r the reference's coarseness, so that it
/// vanishes at the reference. Its cost, in the time model, is (r / x)^q.
struct KnobFit {
    std::string parameter;        // the option it sets, e.g. "--step"
    double referenceValue = 0;    // the finest setting the probes were measured against
    double finest = 0, coarsest = 0;  // the range a choice may take
    std::vector<double> allowed;  // the values a choice may take; empty: any in the range
    bool inverse = false;         // x = 1 / value
    double costExponent = 1;      // q, fitted to the probes' times
    std::vector<QualityProbe> probes;  // this knob moved, the others at their references
    /// The level of detail (--lod-tolerance): the cut through the store's
    /// levels that FrameSettings::lodTolerance selects. Its probes are
    /// measured with the other knobs at a middle value, against the same
    /// setting at tolerance 0, and a choice takes one of them (or 0) with
    /// its measured error and its measured time factor: a cut mixes levels,
    /// and the ray caster's blending across bricks of different levels
    /// costs time (2.5x the frame on lavapipe), which the fewer bricks of a
    /// cache may or may not repay. Of equally fast settings, the one with
    /// fewer bricks wins.
    bool level = false;
    uint64_t referenceBricks = 0;  // level: the bricks resident at tolerance 0
    double referenceSeconds = 0;   // level: the time at tolerance 0
    bool flat = false;            // every probe equals the reference
    double C = 0, p = 1, rmsLogResidual = 0;

    double coarseness(double value) const { return inverse ? 1 / value : value; }
    double error(double value) const;  // the model's; level: the probe's
    double timeFactor(double value) const;  // level: the probe's time over the reference's; else 1
    uint64_t bricks(double value) const;    // level: the probe's resident bricks
};

/// What the probes measured, and the models fitted to them. The knobs'
/// errors add in quadrature (independent sources); the time is
/// seconds = A + B · Π cost, fitted to every probe and the reference.
struct QualityFit {
    std::string technique;
    std::vector<KnobFit> knobs;
    double timeA = 0, timeB = 0;
    double referenceSeconds = 0;  // the reference's update and frame
    double probeSeconds = 0;      // the warm-ups', the probes' and the reference's updates and frames
    std::vector<float> reference; // the reference image (same frame settings); path: none
    /// A setting's predicted error: the knobs' errors summed, not in
    /// quadrature (lao: a coarse cache lattice's error and a long step's
    /// add nearly linearly, measured).
    bool errorsAdd = false;
};

struct QualityChoice {
    std::vector<std::pair<std::string, double>> settings;  // option, value; one per knob
    double predictedError = 0, predictedSeconds = 0;
    std::string reason;  // the fits and why this setting
    /// "--step 0.5" or "--ao-directions 8 --ao-step 0.5".
    std::string label() const;
};

/// Whether `technique` has an automatic choice (ea, phong, pwi, lao, sh, path).
bool hasAutoQuality(const illumination::Technique& technique);

/// Sets the option `parameter` (one a fit's knobs name) of `fs` to `value`.
void applyQuality(FrameSettings& fs, const std::string& parameter, double value);
/// Sets every knob of `choice`.
void applyQuality(FrameSettings& fs, const QualityChoice& choice);

/// Renders the reference and the probes of `fs`'s technique on the volume
/// `r` holds and fits the models. The knobs' own options in `fs` are
/// ignored (the probes set them); the others are kept. Throws InputError
/// naming --quality for a technique without an automatic choice.
QualityFit measureQuality(Renderer& r, const FrameSettings& fs);
/// The time model of a fit's probes (seconds = A + B c; each knob's cost
/// exponent refined over [0, 4]), as measureQuality fits it. `mustRise`
/// (path): the cost grows with the knob, so noise cannot flatten it.
void fitTime(QualityFit& fit, bool mustRise);

/// The fastest setting predicted to reach relative RMSE `targetError`
/// against the fit's reference (the most accurate allowed if none is).
/// Throws InputError naming --error for a target outside (0, 1).
QualityChoice chooseQuality(const QualityFit& fit, double targetError);

/// The most accurate setting predicted to take at most `seconds` for the
/// update and the frame (the fastest allowed if none does). Throws
/// InputError naming --time for a time that is not positive.
QualityChoice chooseQualityForTime(const QualityFit& fit, double seconds);

}  // namespace svi::render
