// GPU images against the CPU reference, analytic checks, robustness.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <glm/glm.hpp>

#include "gpu/buffer.h"
#include "gpu/image.h"
#include "gpu_fixture.h"
#include "reference/model_reference.h"
#include "render/renderer.h"
#include "sparse/slab_source.h"

namespace svi::test {
namespace {

using render::FrameSettings;
using render::TransferFunction;

class RenderGpu : public GpuTest {};

// The count the budget tests check the ledger with: every byte of device
// memory is counted under its owner while it lives, and given back.
TEST_F(RenderGpu, DeviceMemoryIsCountedByOwnerWhileItLives) {
    const auto before = ctx().allocated();
    {
        gpu::Buffer a(ctx(), 100000, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, gpu::MemoryUse::Device, "test buffer");
        gpu::Image b(ctx(), VK_IMAGE_TYPE_3D, VK_FORMAT_R16_UNORM, {20, 30, 40}, "test image");
        gpu::Buffer moved = std::move(a);
        const auto owners = ctx().allocatedByOwner();
        EXPECT_GE(owners.at("test buffer").bytes, 100000u);
        EXPECT_EQ(owners.at("test image").bytes, b.bytes());
        EXPECT_GE(b.bytes(), 20u * 30 * 40 * 2);
        EXPECT_EQ(ctx().allocated().bytes, before.bytes + owners.at("test buffer").bytes + b.bytes());
        EXPECT_EQ(ctx().allocated().allocations, before.allocations + 2);
    }
    const auto owners = ctx().allocatedByOwner();
    EXPECT_EQ(owners.at("test buffer").bytes, 0u);
    EXPECT_EQ(owners.at("test image").bytes, 0u);
    EXPECT_GE(owners.at("test buffer").peakBytes, 100000u);
    EXPECT_EQ(ctx().allocated().bytes, before.bytes);
}

// A smooth field cut into 16^3 bricks (aprons from neighbours) against the
// same field in one brick (a dense copy on the device): no seams.
TEST_F(RenderGpu, BrickedEqualsDenseCopy) {
    auto bricked = sceneStore("marschner-lobb", 64, 16);
    auto dense = sceneStore("marschner-lobb", 64, 64);
    ASSERT_GT(bricked->info().levels[0].totalBricks, 1u);
    ASSERT_EQ(dense->info().levels[0].totalBricks, 1u);
    auto tf = TransferFunction::preset("ct-soft", bricked->info().valueRange);
    auto fs = framed(*bricked, illumination::phongTechnique(), 96, 96);
    render::Renderer a(ctx()), b(ctx());
    a.setVolume(*bricked, tf);
    b.setVolume(*dense, tf);
    auto ia = a.render(fs), ib = b.render(fs);
    std::vector<double> ref(ib.rgba.begin(), ib.rgba.end());
    auto e = reference::compare(ia.rgba, ref);
    std::printf("[ figures ] bricked vs dense: %s\n", e.describe().c_str());
    // The docs say bit-identical: every slot is sampled at the same integer
    // texel offsets with the same weights, wherever it sits in the atlas.
    EXPECT_EQ(ia.rgba, ib.rgba) << "bricked and dense images differ";
    if (ia.rgba != ib.rgba) ADD_FAILURE() << writeFailureImages(testName(), fs.width, fs.height, ia.rgba, ref);
}

// Skipping a slot's invisible sub-blocks (streaming/device_pool.cpp,
// markOccupancy) changes nothing but the samples taken: the image of ea,
// phong and lao (whose cache computes only the texels visible samples read)
// bit for bit, resident and streamed (where a blend bit keeps a brick
// whole), with far fewer samples.
TEST_F(RenderGpu, SubBlockSkipChangesOnlyTheSamplesTaken) {
    auto store = sceneStore("phantom", 64, 16);
    auto tf = TransferFunction::preset("phantom", store->info().valueRange);
    for (const bool stream : {false, true}) {
        // lao at spacings 2 and 4 too: a coarse texel is computed where a
        // visible sample's lattice cell holds it.
        const std::pair<const illumination::Technique*, uint32_t> cases[] = {
            {&illumination::eaTechnique(), 1}, {&illumination::phongTechnique(), 1}, {&illumination::laoTechnique(), 1},
            {&illumination::laoTechnique(), 2}, {&illumination::laoTechnique(), 4}};
        for (const auto& [t, spacing] : cases) {
            SCOPED_TRACE(std::string(t->name()) + " spacing " + std::to_string(spacing) + (stream ? ", streamed" : ", resident"));
            auto fs = framed(*store, *t, 128, 112);
            fs.params.ao.spacing = spacing;
            // A second view from the opposite side: rays leave sub-blocks through both faces of every axis.
            auto back = fs;
            const auto g = render::geometryOf(store->info());
            back.camera = render::frameBox(g.boxMin, g.boxMax, render::Projection::Perspective, -render::kDefaultViewDirection);
            streaming::PoolOptions po;
            po.stream = stream;
            if (stream) po.budgetBytes = 40 * 5832;  // 40 slots of 18^3 u8: a mix of levels
            render::Renderer skip(ctx()), whole(ctx());
            skip.setVolume(*store, tf, po);
            po.subBlockSkip = false;
            whole.setVolume(*store, tf, po);
            for (const auto& view : {fs, back}) {
                const auto a = stream ? skip.renderConverged(view, 16) : skip.render(view);
                const auto b = stream ? whole.renderConverged(view, 16) : whole.render(view);
                std::printf("[ figures ] %s (spacing %u)%s: %llu samples with the sub-block skip, %llu without\n",
                            std::string(t->name()).c_str(), spacing, stream ? " streamed" : "", (unsigned long long)a.samplesTotal,
                            (unsigned long long)b.samplesTotal);
                EXPECT_EQ(a.rgba, b.rgba);
                EXPECT_LT(double(a.samplesTotal), 0.6 * double(b.samplesTotal));
            }
            if (stream) {
                EXPECT_GT(skip.pool().pool().blendEntries(), 0u) << "the streamed pool mixes levels";
            }
        }
    }
}

// A frame larger than the output binding renders in bands of rows: bands of
// 5 rows (the last one shorter) give the image and the sample counts of one
// dispatch, bit for bit, and the same requests.
TEST_F(RenderGpu, BandsOfRowsEqualOneDispatch) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = TransferFunction::preset("ct-soft", store->info().valueRange);
    auto fs = framed(*store, illumination::phongTechnique(), 40, 37);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    const auto whole = r.render(fs);
    fs.maxTileRows = 5;
    const auto bands = r.render(fs);
    EXPECT_EQ(bands.rgba, whole.rgba);
    EXPECT_EQ(bands.samples, whole.samples);
    EXPECT_EQ(bands.feedback.touched, whole.feedback.touched);
}

// A renderer keeps its frame buffers between frames of one band size
// (Renderer::FrameBuffers): a repeated frame allocates nothing on the
// device, each frame still starts from nothing (a path frame of several
// passes adding into the buffers, a frame with more lights, another size in
// between change no later image), and the ledger holds their bytes until
// setVolume gives them back with the pool.
TEST_F(RenderGpu, FrameBuffersAreKeptBetweenFramesAndHoldNothingOver) {
    auto store = sceneStore("phantom", 32, 16);
    auto tf = TransferFunction::preset("ct-soft", store->info().valueRange);
    streaming::MemoryBudget ledger;
    streaming::PoolOptions po;
    po.memory = &ledger;
    render::Renderer r(ctx());
    r.setVolume(*store, tf, po);
    const auto ea = framed(*store, illumination::eaTechnique(), 40, 37);
    auto phong = framed(*store, illumination::phongTechnique(), 40, 37);
    auto path = framed(*store, illumination::pathTechnique(), 40, 37);
    path.params.path.spp = 24;  // three passes
    auto allocations = [&] {
        const auto owners = ctx().allocatedByOwner();
        return owners.at("frame buffers").allocations;
    };
    const auto first = r.render(ea);
    const auto firstPhong = r.render(phong);
    const uint64_t held = ledger.byOwner().at("frame buffers");
    EXPECT_GE(held, 40u * 37 * 20) << "a band's colour and sample counts, accounted after the frame";
    const uint64_t made = allocations();
    const auto again = r.render(ea);
    EXPECT_EQ(allocations(), made) << "a repeated frame allocated frame buffers";
    EXPECT_EQ(again.rgba, first.rgba);
    ASSERT_GT(r.render(path).samplesTotal, 0u);
    auto twoLights = phong;
    twoLights.lights = {illumination::Light{}, illumination::Light{}};
    twoLights.lights[1].vector = {0, 0, -1};
    const auto lit = r.render(twoLights);
    EXPECT_NE(lit.rgba, firstPhong.rgba) << "the second light shows";
    auto small = ea;
    small.width = 20;
    r.render(small);
    const auto afterEa = r.render(ea);
    EXPECT_EQ(afterEa.rgba, first.rgba);
    EXPECT_EQ(afterEa.samples, first.samples);
    EXPECT_EQ(r.render(phong).rgba, firstPhong.rgba);
    r.setVolume(*store, tf, po);
    EXPECT_EQ(ledger.byOwner()["frame buffers"], 0u) << "setVolume keeps the old frame's buffers";
}

// Early ray termination (FrameSettings::terminateBelow, --terminate-below):
// a ray that stops once its transmittance is below T leaves out at most T
// of each channel (colours <= 1) and of the opacity, and takes fewer
// samples; at 0 no ray stops early.
TEST_F(RenderGpu, EarlyTerminationLeavesOutAtMostItsTransmittance) {
    auto store = sceneStore("phantom", 64, 16);
    auto tf = TransferFunction::preset("ct-bone", store->info().valueRange);
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    for (const auto* t : {&illumination::eaTechnique(), &illumination::phongTechnique()}) {
        SCOPED_TRACE(std::string(t->name()));
        auto fs = framed(*store, *t, 64, 56);
        fs.terminateBelow = 0;
        const auto full = r.render(fs);
        for (const double below : {1e-4, 0.02}) {
            fs.terminateBelow = below;
            const auto cut = r.render(fs);
            double worst = 0;
            for (size_t i = 0; i < full.rgba.size(); ++i) worst = std::max(worst, double(full.rgba[i]) - cut.rgba[i]);
            double least = 0;
            for (size_t i = 0; i < full.rgba.size(); ++i) least = std::min(least, double(full.rgba[i]) - cut.rgba[i]);
            std::printf("[ figures ] %s stopping below %g: %llu samples of %llu, at most %.3g left out\n",
                        std::string(t->name()).c_str(), below, (unsigned long long)cut.samplesTotal,
                        (unsigned long long)full.samplesTotal, worst);
            EXPECT_LE(worst, below * (1 + 1e-4) + 1e-6);
            EXPECT_GE(least, -1e-6) << "a stopped ray can only leave light out";
            EXPECT_LT(cut.samplesTotal, full.samplesTotal);
        }
    }
}

TEST_F(RenderGpu, TransparentTransferFunctionGivesExactlyTheBackground) {
    auto store = sceneStore("phantom", 64);
    TransferFunction tf({{0, {1, 1, 1, 0}}, {255, {1, 0, 0, 0}}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto img = r.render(framed(*store, illumination::phongTechnique(), 64, 48));
    for (float v : img.rgba) ASSERT_EQ(v, 0.0f);
    EXPECT_EQ(img.samplesTotal, 0u) << "every brick is invisible, so every ray skips";
    EXPECT_EQ(img.bricksResident, 0u);
}

bool allFinite(const std::vector<float>& v) {
    for (float x : v)
        if (!std::isfinite(x)) return false;
    return true;
}

// Extreme but finite data, camera inside the volume, a point light inside
// the volume at a voxel centre, rays grazing the top face.
TEST_F(RenderGpu, NoNanOrInf) {
    sparse::VolumeInfo vi;
    vi.dims = {40, 36, 33};
    vi.type = sparse::ValueType::F32;
    vi.sourceFormat = "generated";
    std::vector<float> voxels(40 * 36 * 33);
    for (size_t i = 0; i < voxels.size(); ++i) voxels[i] = (i % 7 == 0) ? 3e38f : (i % 5 == 0 ? -3e38f : float(i % 3));
    auto src = sparse::memorySource(vi, std::as_bytes(std::span(voxels)));
    std::string path = scratch_.file("extreme.vdb");
    sparse::writeStore(*src, path);
    auto store = sparse::Store::open(path);
    TransferFunction tf({{-3e38, {1, 0, 0, 1}}, {0, {0, 1, 0, 0.5}}, {1, {0, 0, 1, 1}}, {3e38, {1, 1, 1, 1}}});
    render::Renderer r(ctx());
    r.setVolume(*store, tf);
    auto g = render::geometryOf(store->info());
    glm::dvec3 c = 0.5 * (g.boxMin + g.boxMax);
    for (const auto* t : illumination::techniques()) {
        FrameSettings inside;
        inside.technique = t;
        inside.width = 31;
        inside.height = 29;
        inside.camera.eye = c;
        inside.camera.target = c + glm::dvec3(1, 0.2, 0.1);
        inside.lights = {illumination::parseLight("point:" + std::to_string(std::round(c.x)) + "," +
                                                  std::to_string(std::round(c.y)) + "," + std::to_string(std::round(c.z)))};
        // pwi and path take directional lights: inside the volume it is the camera only.
        if (t == &illumination::pwiTechnique() || t == &illumination::pathTechnique())
            inside.lights = {illumination::parseLight("dir:0.2,-1,0.3")};
        EXPECT_TRUE(allFinite(r.render(inside).rgba)) << t->name() << ": camera and light inside";

        FrameSettings graze = inside;
        graze.camera.projection = render::Projection::Orthographic;
        graze.camera.eye = {c.x, g.boxMax.y, g.boxMax.z + 50};
        graze.camera.target = {c.x, g.boxMax.y, c.z};
        graze.camera.orthoHeight = 10;
        graze.height = 33;  // odd: the middle row lies exactly in the face plane
        graze.lights = {illumination::parseLight("dir:0,-1,0")};
        auto img = r.render(graze);
        EXPECT_TRUE(allFinite(img.rgba)) << t->name() << ": grazing rays";
    }
}

}  // namespace
}  // namespace svi::test
