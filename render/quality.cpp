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
    std::string parameter;
    std::vector<double> probes;
    double reference, finest, coarsest;
};

Knob knobOf(const illumination::Technique& t) {
    const std::string name(t.name());
    if (name == "ea" || name == "phong") return {"--step", {2, 1, 0.5, 0.25}, 1.0 / 32, 1.0 / 16, 4};
    if (name == "pwi") return {"--pwi-step", {2, 1, 0.5, 0.25}, 1.0 / 16, 1.0 / 16, 4};
    throw InputError("", "--quality", "auto is implemented for ea, phong and pwi; " + name + " takes its options as given");
}

}  // namespace

bool hasAutoQuality(const illumination::Technique& t) {
    const std::string name(t.name());
    return name == "ea" || name == "phong" || name == "pwi";
}

void applyQuality(FrameSettings& fs, const std::string& parameter, double value) {
    if (parameter == "--step") fs.stepVoxels = value;
    else if (parameter == "--pwi-step") fs.params.pwi.step = value;
    else throw std::logic_error("applyQuality: unknown parameter " + parameter);
}

QualityChoice chooseQuality(Renderer& r, const FrameSettings& base, double targetError) {
    if (!(targetError > 0 && targetError < 1)) throw InputError("", "--error", "the target must be in (0, 1)");
    const Knob k = knobOf(*base.technique);
    QualityChoice c;
    c.parameter = k.parameter;
    c.referenceValue = k.reference;
    auto frame = [&](double v) {
        FrameSettings fs = base;
        applyQuality(fs, k.parameter, v);
        FrameResult f = r.render(fs);
        c.probeSeconds += f.frameSeconds + f.updateSeconds;
        return f;
    };
    FrameResult ref = frame(k.reference);
    for (double v : k.probes) {
        FrameResult f = frame(v);
        c.probes.push_back({v, relativeRmse(f.rgba, ref.rgba), f.frameSeconds + f.updateSeconds});
    }
    c.reference = std::move(ref.rgba);

    // The error against the reference at r is modelled as e(v) = C (v^p - r^p):
    // it vanishes at the reference. p by a search over [0.25, 4] minimising
    // the squared log residuals, C in closed form for each p.
    const double r0 = k.reference;
    std::vector<QualityProbe> used;
    for (const auto& q : c.probes)
        if (q.error > 0 && std::isfinite(q.error) && q.value > r0) used.push_back(q);
    char why[256];
    if (used.empty()) {  // every probe equals the reference (an empty image): the coarsest will do
        c.value = k.coarsest;
        std::snprintf(why, sizeof why, "every probe equals the reference: the coarsest");
        c.reason = why;
        return c;
    }
    double bestP = 1, bestLogC = 0, bestResidual = 1e300;
    for (double p = 0.25; p <= 4.0001; p += 0.01) {
        double sum = 0;
        for (const auto& q : used) sum += std::log(q.error) - std::log(std::pow(q.value, p) - std::pow(r0, p));
        const double logC = sum / double(used.size());
        double res = 0;
        for (const auto& q : used) {
            const double d = std::log(q.error) - logC - std::log(std::pow(q.value, p) - std::pow(r0, p));
            res += d * d;
        }
        if (res < bestResidual) bestResidual = res, bestP = p, bestLogC = logC;
    }
    const double C = std::exp(bestLogC), p = bestP;
    auto predicted = [&](double v) { return C * (std::pow(v, p) - std::pow(r0, p)); };
    const double v = std::pow(targetError / C + std::pow(r0, p), 1 / p);
    c.value = std::clamp(v, k.finest, k.coarsest);
    c.predictedError = predicted(c.value);
    std::snprintf(why, sizeof why, "fit error = %.3g (%s^%.2f - %g^%.2f) over %zu probes against %s %g, rms log residual %.2f%s",
                  C, k.parameter.c_str() + 2, p, r0, p, used.size(), k.parameter.c_str(), r0,
                  std::sqrt(bestResidual / double(used.size())),
                  v < k.finest ? "; the finest allowed" : v > k.coarsest ? "; the coarsest allowed" : "");
    c.reason = why;
    return c;
}

}  // namespace svi::render
