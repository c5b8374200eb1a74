#include "render/quality.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "render/image_compare.h"
#include "sparse/errors.h"

namespace svi::render {

namespace {

// Per technique: the option, the probed values (coarse to fine), the
// reference value, and the range a choice may take.
struct Knob {
    const char* technique;
    const char* parameter;
    std::vector<double> probes;
    double reference, finest, coarsest;
};

const std::vector<Knob>& knobs() {
    static const std::vector<Knob> k = {
        {"ea", "--step", {2, 1, 0.5, 0.25}, 1.0 / 32, 1.0 / 16, 4},
        {"phong", "--step", {2, 1, 0.5, 0.25}, 1.0 / 32, 1.0 / 16, 4},
        {"pwi", "--pwi-step", {2, 1, 0.5, 0.25}, 1.0 / 16, 1.0 / 16, 4},
    };
    return k;
}

const Knob* findKnob(const illumination::Technique& t) {
    for (const Knob& k : knobs())
        if (t.name() == k.technique) return &k;
    return nullptr;
}

}  // namespace

bool hasAutoQuality(const illumination::Technique& t) { return findKnob(t) != nullptr; }

void applyQuality(FrameSettings& fs, const std::string& parameter, double value) {
    if (parameter == "--step") fs.stepVoxels = value;
    else if (parameter == "--pwi-step") fs.params.pwi.step = value;
    else throw std::logic_error("applyQuality: unknown parameter " + parameter);
}

QualityFit measureQuality(Renderer& r, const FrameSettings& base) {
    const Knob* k = findKnob(*base.technique);
    if (!k)
        throw InputError("", "--quality", "auto is implemented for ea, phong and pwi; " + std::string(base.technique->name()) +
                                              " takes its options as given");
    QualityFit fit;
    fit.parameter = k->parameter;
    fit.referenceValue = k->reference;
    fit.finest = k->finest;
    fit.coarsest = k->coarsest;
    auto frame = [&](double v) {
        FrameSettings fs = base;
        applyQuality(fs, k->parameter, v);
        FrameResult f = r.render(fs);
        fit.probeSeconds += f.frameSeconds + f.updateSeconds;
        return f;
    };
    fit.reference = frame(k->reference).rgba;
    for (double v : k->probes) {
        FrameResult f = frame(v);
        fit.probes.push_back({v, relativeRmse(f.rgba, fit.reference), f.frameSeconds + f.updateSeconds});
    }

    // The error against the reference at r0 is modelled as C (v^p - r0^p):
    // it vanishes at the reference. p by a search over [0.25, 4] minimising
    // the squared log residuals, C in closed form for each p.
    const double r0 = k->reference;
    std::vector<QualityProbe> used;
    for (const auto& q : fit.probes)
        if (q.error > 0 && std::isfinite(q.error) && q.value > r0) used.push_back(q);
    if (used.empty()) {
        fit.flat = true;
        return fit;
    }
    double bestResidual = 1e300;
    for (double p = 0.25; p <= 4.0001; p += 0.01) {
        double sum = 0;
        for (const auto& q : used) sum += std::log(q.error) - std::log(std::pow(q.value, p) - std::pow(r0, p));
        const double logC = sum / double(used.size());
        double res = 0;
        for (const auto& q : used) {
            const double d = std::log(q.error) - logC - std::log(std::pow(q.value, p) - std::pow(r0, p));
            res += d * d;
        }
        if (res < bestResidual) bestResidual = res, fit.p = p, fit.C = std::exp(logC);
    }
    fit.rmsLogResidual = std::sqrt(bestResidual / double(used.size()));
    return fit;
}

QualityChoice chooseQuality(const QualityFit& fit, double targetError) {
    if (!(targetError > 0 && targetError < 1)) throw InputError("", "--error", "the target must be in (0, 1)");
    QualityChoice c;
    c.parameter = fit.parameter;
    if (fit.flat) {  // every probe equals the reference: the coarsest will do
        c.value = fit.coarsest;
        c.reason = "every probe equals the reference: the coarsest";
        return c;
    }
    const double rp = std::pow(fit.referenceValue, fit.p);
    const double v = std::pow(targetError / fit.C + rp, 1 / fit.p);
    c.value = std::clamp(v, fit.finest, fit.coarsest);
    c.predictedError = fit.C * (std::pow(c.value, fit.p) - rp);
    char why[256];
    std::snprintf(why, sizeof why, "fit error = %.3g (%s^%.2f - %g^%.2f) over %zu probes against %s %g, rms log residual %.2f%s",
                  fit.C, fit.parameter.c_str() + 2, fit.p, fit.referenceValue, fit.p, fit.probes.size(),
                  fit.parameter.c_str(), fit.referenceValue, fit.rmsLogResidual,
                  v < fit.finest ? "; the finest allowed" : v > fit.coarsest ? "; the coarsest allowed" : "");
    c.reason = why;
    return c;
}

}  // namespace svi::render
