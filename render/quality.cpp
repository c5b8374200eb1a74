#include "render/quality.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "render/image_compare.h"
#include "sparse/errors.h"

namespace svi::render {

namespace {

// Per technique, its knobs: the option, the probed values (coarse to fine),
// the reference value, the range and the values a choice may take, whether
// more is finer, and the exponent of its cost as expected (fitTime refines
// it). The references are the finest settings svi bench measures the
// techniques' own errors against (--quick), so the chart and the choices
// speak of the same error.
struct Knob {
    const char* parameter;
    std::vector<double> probes;
    double reference, finest, coarsest;
    std::vector<double> allowed;
    bool inverse;
    double costExponent;
    /// Whether the value is a specialisation constant of the passes (a new
    /// value: new pipelines to compile; measureQuality compiles them untimed).
    bool specialises = false;
};

struct TechniqueKnobs {
    const char* technique;
    std::vector<Knob> knobs;
    /// path: unbiased, so its error against the converged image is its
    /// noise, estimated from two seeds per probe; nothing renders the
    /// reference (4096 spp), which stands in the model as r.
    bool unbiased = false;
    /// lao: its knobs' errors add (QualityFit::errorsAdd).
    bool errorsAdd = false;
};

std::vector<double> powersOfTwo(double lo, double hi) {
    std::vector<double> v;
    for (double x = lo; x <= hi; x *= 2) v.push_back(x);
    return v;
}

const std::vector<TechniqueKnobs>& table() {
    // Costs: a ray's samples go as 1 / step; lao's update as its
    // directions; sh's as its cache texels (1 / spacing^3), its
    // coefficients (bands^2) and its directions.
    static const Knob step{"--step", {2, 1, 0.5, 0.25}, 1.0 / 32, 1.0 / 16, 4, {}, false, 1};
    static const std::vector<TechniqueKnobs> t = {
        {"ea", {step}},
        {"phong", {step}},
        {"pwi", {{"--pwi-step", {2, 1, 0.5, 0.25}, 1.0 / 16, 1.0 / 16, 4, {}, false, 1}}},
        {"lao",
         {{"--ao-directions", {4, 8, 16}, 32, 32, 4, {4, 6, 8, 12, 16, 24, 32}, true, 1},
          {"--ao-step", {2, 1, 0.5}, 0.25, 0.25, 2, {}, false, 1},
          {"--ao-spacing", {4, 2}, 1, 1, 8, {1, 2, 4, 8}, false, 3, true}},
         false,
         true},
        {"sh",
         {{"--sh-spacing", {8, 4}, 2, 2, 8, {2, 4, 8}, false, 3},
          {"--sh-bands", {2, 3}, 4, 4, 2, {2, 3, 4}, true, 2, true},
          {"--sh-directions", {16, 32, 64}, 128, 128, 16, {16, 24, 32, 48, 64, 96, 128}, true, 1}}},
        {"path", {{"--spp", {4, 16}, 4096, 4096, 1, powersOfTwo(1, 4096), true, 1}}, true},
    };
    return t;
}

// The level-of-detail tolerances probed, coarse to fine.
const std::vector<double> kLevelProbes = {0.5, 0.2, 0.05, 0.01};

const TechniqueKnobs* findKnobs(const illumination::Technique& t) {
    for (const auto& k : table())
        if (t.name() == k.technique) return &k;
    return nullptr;
}

// The error model C (x^p - r^p) fitted to a knob's probes: p by a search
// over [0.25, 4] minimising the squared log residuals, C in closed form for
// each p. One usable probe fixes p = 1.
void fitError(KnobFit& k) {
    const double r = k.coarseness(k.referenceValue);
    std::vector<std::pair<double, double>> used;  // coarseness, error
    for (const auto& q : k.probes)
        if (q.error > 0 && std::isfinite(q.error) && k.coarseness(q.value) > r) used.push_back({k.coarseness(q.value), q.error});
    if (used.empty()) {
        k.flat = true;
        return;
    }
    double bestResidual = 1e300;
    for (double p = used.size() == 1 ? 1.0 : 0.25; p <= 4.0001; p += 0.01) {
        double sum = 0;
        for (const auto& [x, e] : used) sum += std::log(e) - std::log(std::pow(x, p) - std::pow(r, p));
        const double logC = sum / double(used.size());
        double res = 0;
        for (const auto& [x, e] : used) {
            const double d = std::log(e) - logC - std::log(std::pow(x, p) - std::pow(r, p));
            res += d * d;
        }
        if (res < bestResidual) bestResidual = res, k.p = p, k.C = std::exp(logC);
        if (used.size() == 1) break;
    }
    k.rmsLogResidual = std::sqrt(bestResidual / double(used.size()));
}

double cost(const KnobFit& k, double value) {
    return std::pow(k.coarseness(k.referenceValue) / k.coarseness(value), k.costExponent);
}

// seconds = A + B c with A, B >= 0, by least squares over the points
// (c, seconds); returns the squared residuals. `mustRise`: the cost is
// known to grow with c (path's samples are never free), so a slope that
// timing noise makes zero or negative (two cheap probes, the second
// measured faster) gives way to time proportional to c, not to a flat
// model under which every setting costs alike.
double solveTime(const std::vector<std::pair<double, double>>& pts, double& A, double& B, bool mustRise) {
    double n = 0, sc = 0, st = 0, scc = 0, sct = 0;
    for (const auto& [c, t] : pts) n += 1, sc += c, st += t, scc += c * c, sct += c * t;
    const double det = n * scc - sc * sc;
    A = st / n, B = 0;
    if (det > 0) {
        B = (n * sct - sc * st) / det;
        A = (st - B * sc) / n;
    }
    if (mustRise && B <= 0) {
        A = 0, B = scc > 0 ? sct / scc : 0;
    } else {
        if (B < 0) B = 0, A = st / n;
        if (A < 0) A = 0, B = scc > 0 ? sct / scc : 0;
    }
    double sse = 0;
    for (const auto& [c, t] : pts) sse += (A + B * c - t) * (A + B * c - t);
    return sse;
}

}  // namespace

// The time model, fitted to the reference and every probe, c the product
// of the knobs' costs (r / x)^q. Each knob's q starts at what its
// algorithm leads one to expect and is refined over [0, 4] by coordinate
// descent: the probes measure it (sh's band count costs far less than its
// coefficients suggest: the rays dominate).
void fitTime(QualityFit& fit, bool mustRise) {
    auto points = [&] {
        std::vector<std::pair<double, double>> pts;  // cost, seconds
        if (!fit.reference.empty()) pts.push_back({1.0, fit.referenceSeconds});
        for (const auto& k : fit.knobs)
            if (!k.level)
                for (const auto& q : k.probes) pts.push_back({cost(k, q.value), q.seconds});
        return pts;
    };
    for (int round = 0; round < 3; ++round)
        for (auto& k : fit.knobs) {
            // Three times at least (its probes and the reference) to tell
            // an exponent from the line's offset and slope.
            if (k.level || k.probes.size() + (fit.reference.empty() ? 0 : 1) < 3) continue;
            double best = 1e300, bestQ = k.costExponent;
            for (double q = 0; q <= 4.0001; q += 0.05) {
                k.costExponent = q;
                double A, B;
                const double sse = solveTime(points(), A, B, mustRise);
                if (sse < best - 1e-15) best = sse, bestQ = q;
            }
            k.costExponent = bestQ;
        }
    solveTime(points(), fit.timeA, fit.timeB, mustRise);
}

namespace {

// The values a choice of `k` may take: its allowed list, or 129 values
// spaced evenly in log between its finest and coarsest.
std::vector<double> candidates(const KnobFit& k) {
    const double lo = std::min(k.finest, k.coarsest), hi = std::max(k.finest, k.coarsest);
    std::vector<double> v;
    if (!k.allowed.empty()) {
        for (double a : k.allowed)
            if (a >= lo && a <= hi) v.push_back(a);
        return v;
    }
    const int n = 128;
    for (int i = 0; i <= n; ++i) v.push_back(lo * std::pow(hi / lo, double(i) / n));
    return v;
}

struct Candidate {
    std::vector<double> values;  // one per knob
    double error = 0, seconds = 0;
    uint64_t bricks = 0;  // with a level knob: the bricks its value keeps resident
};

// Every combination of the knobs' candidate values, with its predicted
// error (the knobs' errors in quadrature) and time (the time model, times
// the level's measured factor).
std::vector<Candidate> allCandidates(const QualityFit& fit) {
    std::vector<Candidate> out{{{}, 0, 0, 0}};
    for (const auto& k : fit.knobs) {
        std::vector<Candidate> next;
        for (const auto& c : out)
            for (double v : candidates(k)) {
                Candidate d = c;
                d.values.push_back(v);
                next.push_back(std::move(d));
            }
        out = std::move(next);
    }
    for (auto& c : out) {
        double e2 = 0, sumErrors = 0, product = 1, factor = 1;
        for (size_t i = 0; i < c.values.size(); ++i) {
            const KnobFit& k = fit.knobs[i];
            const double e = k.error(c.values[i]);
            e2 += e * e;
            sumErrors += e;
            if (k.level) {
                factor = k.timeFactor(c.values[i]);
                c.bricks = k.bricks(c.values[i]);
            } else {
                product *= cost(k, c.values[i]);
            }
        }
        c.error = fit.errorsAdd ? sumErrors : std::sqrt(e2);
        c.seconds = (fit.timeA + fit.timeB * product) * factor;
    }
    return out;
}

QualityChoice describe(const QualityFit& fit, const Candidate& c, const std::string& why) {
    QualityChoice q;
    q.predictedError = c.error;
    q.predictedSeconds = c.seconds;
    std::string reason;
    char buf[320];
    for (size_t i = 0; i < c.values.size(); ++i) {
        const KnobFit& k = fit.knobs[i];
        q.settings.push_back({k.parameter, c.values[i]});
        const char* x = k.inverse ? "1/" : "";
        const std::string name = k.parameter.substr(2);
        if (k.level) {
            reason += name + ", measured:";
            for (const auto& p : k.probes) {
                std::snprintf(buf, sizeof buf, " %g: error %.3g, %llu bricks, time x %.2f;", p.value, p.error,
                              (unsigned long long)p.bricks, k.timeFactor(p.value));
                reason += buf;
            }
            std::snprintf(buf, sizeof buf, " 0: %llu bricks; ", (unsigned long long)k.referenceBricks);
        } else if (k.flat) {
            std::snprintf(buf, sizeof buf, "%s: every probe equals the reference; ", name.c_str());
        } else {
            std::snprintf(buf, sizeof buf, "%s: error %.3g ((%s%s)^%.2f - (%s%g)^%.2f) over %zu probes, rms log residual %.2f; ",
                          name.c_str(), k.C, x, name.c_str(), k.p, x, k.referenceValue, k.p, k.probes.size(),
                          k.rmsLogResidual);
        }
        reason += buf;
    }
    std::snprintf(buf, sizeof buf, "time %.3g + %.3g x cost s; predicted error %.3g in %.3g s against the reference (",
                  fit.timeA, fit.timeB, c.error, c.seconds);
    reason += buf;
    for (size_t i = 0; i < c.values.size(); ++i) {
        std::snprintf(buf, sizeof buf, "%s%s %g", i ? " " : "", fit.knobs[i].parameter.c_str(), fit.knobs[i].referenceValue);
        reason += buf;
    }
    reason += ")" + why;
    q.reason = reason;
    return q;
}

}  // namespace

double KnobFit::timeFactor(double value) const {
    for (const auto& q : probes)
        if (q.value == value && referenceSeconds > 0) return q.seconds / referenceSeconds;
    return 1;
}

uint64_t KnobFit::bricks(double value) const {
    for (const auto& q : probes)
        if (q.value == value) return q.bricks;
    return referenceBricks;
}

double KnobFit::error(double value) const {
    if (level) {
        for (const auto& q : probes)
            if (q.value == value) return q.error;
        return 0;  // the reference
    }
    if (flat) return 0;
    const double x = coarseness(value), r = coarseness(referenceValue);
    return x <= r ? 0.0 : C * (std::pow(x, p) - std::pow(r, p));
}

std::string QualityChoice::label() const {
    std::string s;
    char buf[64];
    for (const auto& [p, v] : settings) {
        std::snprintf(buf, sizeof buf, "%s%s %.3g", s.empty() ? "" : " ", p.c_str(), v);
        s += buf;
    }
    return s;
}

bool hasAutoQuality(const illumination::Technique& t) { return findKnobs(t) != nullptr; }

void applyQuality(FrameSettings& fs, const std::string& parameter, double value) {
    auto count = [&] { return uint32_t(std::lround(value)); };
    if (parameter == "--step") fs.stepVoxels = value;
    else if (parameter == "--pwi-step") fs.params.pwi.step = value;
    else if (parameter == "--ao-directions") fs.params.ao.directions = count();
    else if (parameter == "--ao-step") fs.params.ao.step = value;
    else if (parameter == "--ao-spacing") fs.params.ao.spacing = count();
    else if (parameter == "--sh-spacing") fs.params.sh.spacing = count();
    else if (parameter == "--sh-bands") fs.params.sh.bands = count();
    else if (parameter == "--sh-directions") fs.params.sh.directions = count();
    else if (parameter == "--lod-tolerance") fs.lodTolerance = value;
    else if (parameter == "--spp") fs.params.path.spp = count();
    else throw std::logic_error("applyQuality: unknown parameter " + parameter);
}

void applyQuality(FrameSettings& fs, const QualityChoice& choice) {
    for (const auto& [p, v] : choice.settings) applyQuality(fs, p, v);
}

QualityFit measureQuality(Renderer& r, const FrameSettings& base) {
    const TechniqueKnobs* t = findKnobs(*base.technique);
    if (!t) {
        std::string names;
        for (const auto& k : table()) names += (names.empty() ? "" : ", ") + std::string(k.technique);
        throw InputError("", "--quality", "auto is implemented for " + names + "; " + std::string(base.technique->name()) +
                                              " takes its options as given");
    }
    QualityFit fit;
    fit.technique = t->technique;
    fit.errorsAdd = t->errorsAdd;
    auto knobFit = [](const Knob& k) {
        KnobFit kf;
        kf.parameter = k.parameter;
        kf.referenceValue = k.reference;
        kf.finest = k.finest;
        kf.coarsest = k.coarsest;
        kf.allowed = k.allowed;
        kf.inverse = k.inverse;
        kf.costExponent = k.costExponent;
        return kf;
    };
    if (t->unbiased) {
        // Two renders with different seeds differ by sqrt(2) times each
        // one's noise, which is its distance to the converged image.
        for (const Knob& k : t->knobs) {
            KnobFit kf = knobFit(k);
            for (double v : k.probes) {
                FrameSettings a = base;
                applyQuality(a, k.parameter, v);
                FrameSettings b = a;
                b.params.path.seed = a.params.path.seed + 1;
                FrameResult fa = r.render(a), fb = r.render(b);
                QualityProbe q;
                q.value = v;
                q.error = relativeRmse(fa.rgba, fb.rgba) / std::sqrt(2.0);
                q.seconds = 0.5 * (fa.frameSeconds + fb.frameSeconds);
                fit.probeSeconds += fa.frameSeconds + fb.frameSeconds;
                kf.probes.push_back(q);
            }
            fitError(kf);
            fit.knobs.push_back(std::move(kf));
        }
        fitTime(fit, true);
        return fit;
    }
    FrameSettings reference = base;
    for (const Knob& k : t->knobs) applyQuality(reference, k.parameter, k.reference);
    // The passes' shader variants compile before anything is timed. A knob
    // that is a specialisation constant (a cache spacing) selects another
    // pipeline per value, and llvmpipe compiles a pipeline at its first
    // dispatch: inside a probe's timed update that is seconds (about 20 s a
    // probe under GPU-assisted validation from a cold shader cache), which
    // is no cost of the setting. So one untimed render per value of such a
    // knob (the reference's and the probes'), every other knob at its
    // cheapest probe, the settings all different from the timed ones'.
    for (size_t i = 0; i < t->knobs.size(); ++i) {
        const Knob& k = t->knobs[i];
        if (!k.specialises) continue;
        std::vector<double> values = k.probes;
        values.push_back(k.reference);
        for (double v : values) {
            FrameSettings warm = reference;
            for (size_t j = 0; j < t->knobs.size(); ++j)
                if (j != i) applyQuality(warm, t->knobs[j].parameter, t->knobs[j].probes.front());
            applyQuality(warm, k.parameter, v);
            const FrameResult f = r.render(warm);
            fit.probeSeconds += f.frameSeconds + f.updateSeconds;  // what choosing cost, compiles included
        }
    }
    auto frame = [&](const FrameSettings& fs, double& seconds) {
        FrameResult f = r.render(fs);
        seconds = f.frameSeconds + f.updateSeconds;
        fit.probeSeconds += seconds;
        return f;
    };
    fit.reference = frame(reference, fit.referenceSeconds).rgba;
    for (const Knob& k : t->knobs) {
        KnobFit kf = knobFit(k);
        for (double v : k.probes) {
            FrameSettings fs = reference;
            applyQuality(fs, k.parameter, v);
            QualityProbe q;
            q.value = v;
            q.error = relativeRmse(frame(fs, q.seconds).rgba, fit.reference);
            kf.probes.push_back(q);
        }
        fitError(kf);
        fit.knobs.push_back(std::move(kf));
    }
    fitTime(fit, false);

    // The level of detail, probed with every other knob at its middle probe
    // (cheap, and the level's error adds to theirs) against that setting at
    // tolerance 0. The last render leaves a cut in the pool: the next one at
    // another tolerance loads it anew.
    FrameSettings middle = reference;
    for (const Knob& k : t->knobs) applyQuality(middle, k.parameter, k.probes[k.probes.size() / 2]);
    middle.lodTolerance = 0;
    KnobFit lk;
    lk.parameter = "--lod-tolerance";
    lk.level = true;
    lk.coarsest = kLevelProbes.front();
    lk.allowed = {0};  // and the probes
    double seconds = 0;
    const FrameResult whole = frame(middle, seconds);
    lk.referenceBricks = whole.bricksResident;
    lk.referenceSeconds = seconds;
    for (double f : kLevelProbes) {
        FrameSettings fs = middle;
        fs.lodTolerance = f;
        QualityProbe q;
        q.value = f;
        const FrameResult cut = frame(fs, q.seconds);
        q.error = relativeRmse(cut.rgba, whole.rgba);
        q.bricks = cut.bricksResident;
        lk.probes.push_back(q);
        lk.allowed.push_back(f);
    }
    fit.knobs.push_back(std::move(lk));
    return fit;
}

namespace {

// Of the candidates that `meet` the target, the one `better` prefers; when
// none does, the one `fallback` prefers, saying so with `missed`.
template <class Meets, class Better, class Fallback>
QualityChoice pick(const QualityFit& fit, Meets meets, Better better, Fallback fallback, const char* missed) {
    const auto all = allCandidates(fit);
    const Candidate* best = nullptr;
    for (const auto& c : all)
        if (meets(c) && (!best || better(c, *best))) best = &c;
    if (best) return describe(fit, *best, "");
    for (const auto& c : all)
        if (!best || fallback(c, *best)) best = &c;
    return describe(fit, *best, missed);
}

}  // namespace

QualityChoice chooseQuality(const QualityFit& fit, double targetError) {
    if (!(targetError > 0 && targetError < 1)) throw InputError("", "--error", "the target must be in (0, 1)");
    // The fastest; of equally fast, fewer bricks, then the more accurate.
    return pick(
        fit, [&](const Candidate& c) { return c.error <= targetError; },
        [](const Candidate& c, const Candidate& b) {
            return c.seconds != b.seconds ? c.seconds < b.seconds : c.bricks != b.bricks ? c.bricks < b.bricks : c.error < b.error;
        },
        [](const Candidate& c, const Candidate& b) { return c.error < b.error; },
        "; no setting is predicted to reach the target: the most accurate allowed");
}

QualityChoice chooseQualityForTime(const QualityFit& fit, double seconds) {
    if (!(seconds > 0 && std::isfinite(seconds))) throw InputError("", "--time", "must be a positive number of seconds");
    // The most accurate; of equally accurate, fewer bricks, then the faster.
    return pick(
        fit, [&](const Candidate& c) { return c.seconds <= seconds; },
        [](const Candidate& c, const Candidate& b) {
            return c.error != b.error ? c.error < b.error : c.bricks != b.bricks ? c.bricks < b.bricks : c.seconds < b.seconds;
        },
        [](const Candidate& c, const Candidate& b) { return c.seconds < b.seconds; },
        "; no setting is predicted to fit the time: the fastest allowed");
}

}  // namespace svi::render
