// --quality auto (render/quality.h): the chosen setting reaches the target
// error against the technique's finest setting, without being much finer
// than the target needs; a time target gives the most accurate setting the
// model predicts to fit it.
#include <gtest/gtest.h>

#include <cstdio>

#include "gpu_fixture.h"
#include "render/image_compare.h"
#include "render/quality.h"
#include "render/renderer.h"
#include "sparse/errors.h"

namespace svi::test {
namespace {

class Quality : public GpuTest {};

render::FrameSettings frameOf(const sparse::Store& store, const char* technique, uint32_t pixels) {
    render::FrameSettings fs;
    fs.technique = &illumination::findTechnique(technique);
    fs.width = fs.height = pixels;
    const auto g = render::geometryOf(store.info());
    fs.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
    return fs;
}

TEST_F(Quality, AutoReachesTheTargetErrorWithoutOverdoingIt) {
    auto store = sceneStore("phantom", 32, 16);
    const auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    for (const char* t : {"ea", "phong", "pwi", "lao", "sh"}) {
        const auto base = frameOf(*store, t, 48);
        const auto fit = render::measureQuality(r, base);
        for (double target : {0.05, 0.01}) {
            auto fs = base;
            const auto choice = render::chooseQuality(fit, target);
            render::applyQuality(fs, choice);
            const double reached = render::relativeRmse(r.render(fs).rgba, fit.reference);
            std::printf("[ figures ] quality auto, %s, target %g: %s, reached %.3g (%s)\n", t, target,
                        choice.label().c_str(), reached, choice.reason.c_str());
            EXPECT_LT(reached, 1.25 * target) << t;
            if (std::string(t) != "sh") {
                EXPECT_GT(reached, 0.4 * target) << t << ": finer than the target needs";
                continue;
            }
            // sh's knobs take few values (spacing 2, 4, 8; bands 2 to 4), so
            // its error moves in steps: not overdoing it means that one knob
            // one value coarser, as measured, misses the target.
            for (size_t i = 0; i < fit.knobs.size(); ++i) {
                const auto& k = fit.knobs[i];
                if (k.level) continue;  // chosen by its own rule, a quarter of the target
                const double x = k.coarseness(choice.settings[i].second);
                double next = 0;
                for (double v : k.allowed)
                    if (k.coarseness(v) > x && (next == 0 || k.coarseness(v) < k.coarseness(next))) next = v;
                if (next == 0) continue;  // already the coarsest
                auto coarser = fs;
                render::applyQuality(coarser, k.parameter, next);
                const double e = render::relativeRmse(r.render(coarser).rgba, fit.reference);
                std::printf("[ figures ]   %s one value coarser (%g): %.3g\n", k.parameter.c_str(), next, e);
                EXPECT_GT(e, 0.8 * target) << t << ": " << k.parameter << " " << next << " reaches the target too";
            }
        }
    }
}

// The choice from a fit, without renders: the models below are known, so
// the choices are too.
render::QualityFit twoKnobFit() {
    render::QualityFit fit;
    render::KnobFit step;  // error = 0.1 (step - 0.25), cost 0.25 / step
    step.parameter = "--ao-step";
    step.referenceValue = step.finest = 0.25;
    step.coarsest = 2;
    step.C = 0.1;
    step.p = 1;
    render::KnobFit dirs;  // error = 0.2 (1/n - 1/32), cost n / 32
    dirs.parameter = "--ao-directions";
    dirs.referenceValue = dirs.finest = 32;
    dirs.coarsest = 4;
    dirs.allowed = {4, 8, 16, 32};
    dirs.inverse = true;
    dirs.C = 0.2;
    dirs.p = 1;
    fit.knobs = {step, dirs};
    fit.timeA = 0.1;
    fit.timeB = 8;  // the reference takes 8.1 s
    return fit;
}

TEST(QualityChoice, AnErrorTargetGetsTheFastestSettingPredictedToReachIt) {
    const auto fit = twoKnobFit();
    for (double target : {0.002, 0.01, 0.05, 0.2}) {
        const auto c = render::chooseQuality(fit, target);
        EXPECT_LE(c.predictedError, target);
        ASSERT_EQ(c.settings.size(), 2u);
        // Every allowed direction count with the step solved for the rest of
        // the target: none is faster than the choice (up to the step grid).
        for (double n : fit.knobs[1].allowed) {
            const double ed = fit.knobs[1].error(n);
            if (ed > target) continue;
            const double step = std::min(2.0, 0.25 + std::sqrt(target * target - ed * ed) / 0.1);
            const double seconds = 0.1 + 8 * (0.25 / step) * (n / 32);
            EXPECT_GE(seconds, c.predictedSeconds * 0.97) << "target " << target << ": " << n << " directions";
        }
    }
    // Finer targets never get faster settings.
    EXPECT_GE(render::chooseQuality(fit, 0.01).predictedSeconds, render::chooseQuality(fit, 0.05).predictedSeconds);
    EXPECT_THROW(render::chooseQuality(fit, 0), InputError);
    EXPECT_THROW(render::chooseQuality(fit, 1), InputError);
}

// lao's knobs' errors add (a coarse cache lattice's and a long step's,
// measured): with errorsAdd the choice's predicted error is the sum of its
// knobs' errors and reaches the target, where the quadrature sum would have
// let a coarser, faster setting through.
TEST(QualityChoice, ErrorsThatAddGetTheSettingTheirSumAllows) {
    auto fit = twoKnobFit();
    for (double target : {0.01, 0.05}) {
        fit.errorsAdd = false;
        const auto quadrature = render::chooseQuality(fit, target);
        fit.errorsAdd = true;
        const auto sum = render::chooseQuality(fit, target);
        double summed = 0;
        for (size_t i = 0; i < sum.settings.size(); ++i) summed += fit.knobs[i].error(sum.settings[i].second);
        EXPECT_NEAR(sum.predictedError, summed, 1e-12) << "target " << target;
        EXPECT_LE(sum.predictedError, target);
        double quadratureSummed = 0;
        for (size_t i = 0; i < quadrature.settings.size(); ++i)
            quadratureSummed += fit.knobs[i].error(quadrature.settings[i].second);
        EXPECT_GT(quadratureSummed, target) << "the quadrature choice's errors sum beyond the target";
        EXPECT_GT(sum.predictedSeconds, quadrature.predictedSeconds) << "so the sum's choice is finer";
    }
}

// path's time model with its two probes' times flipped by noise (the
// 16-spp probe measured faster than the 4-spp one, as under a loaded
// machine): samples are never free, so the model stays proportional to the
// samples and an error target gets the fewest samples predicted to reach it
// (noise C/sqrt(spp) - C/64 <= 0.05 with C = 1: 256 of the powers of two),
// not the most accurate setting of a flat model (4096).
TEST(QualityChoice, PathsTimeGrowsWithItsSamplesWhateverTheNoise) {
    render::QualityFit fit;
    fit.technique = "path";
    render::KnobFit k;
    k.parameter = "--spp";
    k.referenceValue = k.finest = 4096;
    k.coarsest = 1;
    for (double v = 1; v <= 4096; v *= 2) k.allowed.push_back(v);
    k.inverse = true;
    k.C = 1;
    k.p = 0.5;
    k.probes = {{4, 0.5, 0.20}, {16, 0.25, 0.15}};
    fit.knobs = {k};
    render::fitTime(fit, true);
    EXPECT_GT(fit.timeB, 0);
    const auto c = render::chooseQuality(fit, 0.05);
    ASSERT_EQ(c.settings.size(), 1u);
    EXPECT_EQ(c.settings[0].second, 256) << c.label() << " (" << c.reason << ")";
}

TEST(QualityChoice, ATimeTargetGetsTheMostAccurateSettingPredictedToFit) {
    const auto fit = twoKnobFit();
    double lastError = 1e9;
    for (double seconds : {0.3, 1.0, 2.0, 8.1}) {
        const auto c = render::chooseQualityForTime(fit, seconds);
        EXPECT_LE(c.predictedSeconds, seconds);
        EXPECT_LE(c.predictedError, lastError) << "more time never gives a worse setting";
        lastError = c.predictedError;
        for (double n : fit.knobs[1].allowed) {
            // The finest step that fits with n directions.
            const double step = std::max(0.25, 8 * 0.25 * (n / 32) / (seconds - 0.1));
            if (step > 2) continue;
            const double e = std::hypot(0.1 * (step - 0.25), fit.knobs[1].error(n));
            EXPECT_GE(e, c.predictedError * 0.97) << seconds << " s: " << n << " directions";
        }
    }
    EXPECT_NEAR(render::chooseQualityForTime(fit, 8.1).predictedError, 0, 1e-12) << "the reference fits its own time";
    const auto tooShort = render::chooseQualityForTime(fit, 0.01);
    EXPECT_EQ(tooShort.settings[0].second, 2);
    EXPECT_EQ(tooShort.settings[1].second, 4);
    EXPECT_NE(tooShort.reason.find("the fastest allowed"), std::string::npos);
    EXPECT_THROW(render::chooseQualityForTime(fit, 0), InputError);
}

TEST(QualityChoice, TheLevelOfDetailIsTakenWhereItCostsNoTime) {
    auto fit = twoKnobFit();
    render::KnobFit level;
    level.parameter = "--lod-tolerance";
    level.level = true;
    level.coarsest = 0.5;
    level.allowed = {0, 0.5, 0.05};
    level.referenceBricks = 400;
    level.referenceSeconds = 1;
    level.probes = {{0.5, 0.2, 0.5, 100}, {0.05, 0.001, 0.9, 300}};  // value, error, seconds, bricks
    fit.knobs.push_back(level);
    auto tolerance = [](const render::QualityChoice& c) { return c.settings.back().second; };
    const auto c = render::chooseQuality(fit, 0.05);
    EXPECT_EQ(tolerance(c), 0.05) << "faster, and within the target: " << c.reason;
    EXPECT_LE(c.predictedError, 0.05);
    EXPECT_EQ(tolerance(render::chooseQuality(fit, 0.3)), 0.5) << "a loose target takes the coarse cut";
    for (auto& p : fit.knobs.back().probes) p.seconds = 2.5;  // the cuts' blending costs more than they save
    EXPECT_EQ(tolerance(render::chooseQuality(fit, 0.05)), 0);
    EXPECT_EQ(tolerance(render::chooseQualityForTime(fit, 100)), 0) << "no time limit: the most accurate";
}

TEST_F(Quality, TheTimeModelFollowsTheProbes) {
    // Each probe's time as the fitted model predicts it: within a factor 2
    // (a bound on the model's fit, not a timing assertion: the probes' own
    // measured times are its data, and another test may share the cores).
    auto store = sceneStore("phantom", 24, 16);
    render::Renderer r(ctx());
    r.setVolume(*store, render::TransferFunction::preset("ct-soft", store->info().valueRange));
    const auto fit = render::measureQuality(r, frameOf(*store, "lao", 32));
    ASSERT_EQ(fit.knobs.size(), 4u);  // directions, AO step, cache spacing, level of detail
    for (size_t i = 0; i < fit.knobs.size(); ++i)
        for (const auto& q : fit.knobs[i].probes) {
            if (fit.knobs[i].level) continue;  // not in the time model
            const double c = std::pow(fit.knobs[i].coarseness(fit.knobs[i].referenceValue) / fit.knobs[i].coarseness(q.value),
                                      fit.knobs[i].costExponent);
            const double predicted = fit.timeA + fit.timeB * c;
            std::printf("[ figures ] lao time model, %s %g: measured %.3f s, predicted %.3f s\n",
                        fit.knobs[i].parameter.c_str(), q.value, q.seconds, predicted);
            EXPECT_LT(predicted, 2 * q.seconds + 0.01) << fit.knobs[i].parameter << " " << q.value;
            EXPECT_GT(predicted, q.seconds / 2 - 0.01) << fit.knobs[i].parameter << " " << q.value;
        }
    // lao's update traces every direction alike: its cost is linear in them
    // (the exponent the fit finds, not the one it starts from). Measured 1.0
    // alone, but 2.15 once with other tests loading both cores: the bounds
    // hold the fit to a cost that grows with the directions, short of the
    // search's end (4).
    EXPECT_GT(fit.knobs[0].costExponent, 0.5) << fit.knobs[0].parameter;
    EXPECT_LT(fit.knobs[0].costExponent, 3) << fit.knobs[0].parameter;
}

// path is unbiased: its error is its noise, which falls as 1/sqrt(spp); the
// choice for a target reaches it, as two more seeds measure.
TEST_F(Quality, PathChoosesItsSamplesFromItsNoise) {
    auto store = sceneStore("phantom", 16, 16);
    render::Renderer r(ctx());
    r.setVolume(*store, render::TransferFunction::preset("ct-soft", store->info().valueRange));
    const auto base = frameOf(*store, "path", 32);
    const auto fit = render::measureQuality(r, base);
    ASSERT_EQ(fit.knobs.size(), 1u);
    EXPECT_TRUE(fit.reference.empty()) << "no reference render";
    EXPECT_NEAR(fit.knobs[0].p, 0.5, 0.15) << "noise falls as 1/sqrt(spp)";
    const auto c = render::chooseQuality(fit, 0.05);
    auto a = base;
    render::applyQuality(a, c);
    auto b = a;
    b.params.path.seed = 1000;
    const double noise = render::relativeRmse(r.render(a).rgba, r.render(b).rgba) / std::sqrt(2.0);
    std::printf("[ figures ] path auto for 0.05: %s, noise %.3g (%s)\n", c.label().c_str(), noise, c.reason.c_str());
    EXPECT_LT(noise, 1.25 * 0.05);
    EXPECT_GT(noise, 0.5 * 0.05) << "more samples than the target needs";
}

}  // namespace
}  // namespace svi::test
