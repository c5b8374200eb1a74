// --quality auto (render/quality.h): the chosen setting reaches the target
// error against the technique's finest setting, without being much finer
// than the target needs.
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

TEST_F(Quality, AutoReachesTheTargetErrorWithoutOverdoingIt) {
    auto store = sceneStore("phantom", 32, 16);
    const auto tf = render::TransferFunction::preset("ct-soft", store->info().valueRange);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    for (const char* t : {"ea", "phong", "pwi"}) {
        render::FrameSettings base;
        base.technique = &illumination::findTechnique(t);
        base.width = base.height = 48;
        const auto g = render::geometryOf(store->info());
        base.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective);
        const auto fit = render::measureQuality(r, base);
        for (double target : {0.05, 0.01}) {
            auto fs = base;
            const auto choice = render::chooseQuality(fit, target);
            render::applyQuality(fs, choice.parameter, choice.value);
            const double reached = render::relativeRmse(r.render(fs).rgba, fit.reference);
            std::printf("[ figures ] quality auto, %s, target %g: %s %.3g, reached %.3g (%s)\n", t, target,
                        choice.parameter.c_str(), choice.value, reached, choice.reason.c_str());
            EXPECT_LT(reached, 1.25 * target) << t;
            EXPECT_GT(reached, 0.4 * target) << t << ": finer than the target needs";
        }
    }
}

TEST_F(Quality, TechniquesWithoutAnAutoChoiceAreRefused) {
    auto store = sceneStore("phantom", 16, 16);
    render::Renderer r(ctx());
    r.setVolume(*store, render::TransferFunction::preset("ct-soft", store->info().valueRange));
    render::FrameSettings fs;
    fs.technique = &illumination::laoTechnique();
    EXPECT_THROW(render::measureQuality(r, fs), InputError);
    fs.technique = &illumination::eaTechnique();
    fs.width = fs.height = 8;
    EXPECT_THROW(render::chooseQuality(render::measureQuality(r, fs), 0), InputError);
}

}  // namespace
}  // namespace svi::test
