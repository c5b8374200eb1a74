#include "gpu_fixture.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "render/image_io.h"
#include "sparse/slab_source.h"

namespace svi::test {

gpu::Context* sharedContext(std::string* whyNot) {
    static std::string error;
    static std::unique_ptr<gpu::Context> ctx = [] {
        gpu::ContextOptions o;
        o.validation = true;
        auto r = gpu::Context::create(o);
        if (!r) {
            error = r.error().text();
            return std::unique_ptr<gpu::Context>();
        }
        return std::move(r.value());
    }();
    if (whyNot) *whyNot = error;
    return ctx.get();
}

bool vulkanRequired() {
    const char* v = std::getenv("SVI_REQUIRE_VULKAN");
    return v && *v && std::string(v) != "0";
}

void GpuTest::SetUp() {
    std::string why;
    ctx_ = sharedContext(&why);
    if (!ctx_) {
        // tools/test.sh sets SVI_REQUIRE_VULKAN=1 after tools/setup.sh has
        // installed lavapipe and the validation layer: a skip there is a failure.
        if (vulkanRequired())
            FAIL() << "SVI_REQUIRE_VULKAN is set but there is no usable Vulkan device with the validation layer: " << why;
        std::fprintf(stderr, "SKIPPED %s: no usable Vulkan device with the validation layer: %s\n", testName().c_str(),
                     why.c_str());
        GTEST_SKIP() << "no usable Vulkan device with the validation layer: " << why;
    }
    if (!ctx_->validationEnabled()) FAIL() << "the shared context runs without the validation layer";
    // Messages raised while the shared context was created belong to no test;
    // every test fails while there are any.
    const auto m = ctx_->validationMessages();
    for (size_t i = 0; i < ctx_->creationMessageCount(); ++i)
        ADD_FAILURE() << "validation layer, while the shared context was created: " << m[i];
    messagesBefore_ = m.size();
}

void GpuTest::TearDown() {
    if (!ctx_ || !ctx_->validationEnabled()) return;
    auto m = ctx_->validationMessages();
    for (size_t i = messagesBefore_; i < m.size(); ++i) ADD_FAILURE() << "validation layer: " << m[i];
}

render::FrameSettings GpuTest::framed(const sparse::Store& store, const illumination::Technique& technique, uint32_t w,
                                      uint32_t h, render::Projection projection) {
    render::FrameSettings fs;
    fs.technique = &technique;
    fs.width = w;
    fs.height = h;
    const auto g = render::geometryOf(store.info());
    fs.camera = render::frameBox(g.boxMin, g.boxMax, projection);
    return fs;
}

std::unique_ptr<sparse::Store> GpuTest::sceneStore(const std::string& scene, uint64_t size, uint32_t brickSize) {
    auto src = sparse::makeScene(scene, size);
    std::string path = scratch_.file(scene + "-" + std::to_string(size) + "-b" + std::to_string(brickSize) + ".vdb");
    sparse::WriteOptions wo;
    wo.brickSize = brickSize;
    sparse::writeStore(*src, path, wo);
    return sparse::Store::open(path);
}

std::unique_ptr<sparse::Store> GpuTest::homogeneousStore(uint64_t n, double spacing) {
    sparse::VolumeInfo vi;
    vi.dims = {n, n, n};
    vi.type = sparse::ValueType::F32;
    vi.spacing = {spacing, spacing, spacing};
    vi.sourceFormat = "generated";
    std::vector<float> voxels(n * n * n, 1.0f);
    auto src = sparse::memorySource(vi, std::as_bytes(std::span(voxels)));
    sparse::WriteOptions wo;
    wo.brickSize = 16;
    const std::string path = scratch_.file("homogeneous-" + std::to_string(n) + ".vdb");
    sparse::writeStore(*src, path, wo);
    return sparse::Store::open(path);
}

std::string testName() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    return std::string(info->test_suite_name()) + "." + info->name();
}

std::string writeFailureImages(const std::string& testName, uint32_t w, uint32_t h, const std::vector<float>& actual,
                               const std::vector<double>& reference) {
    auto dir = std::filesystem::temp_directory_path() / "svi-render-test-failures" / testName;
    std::filesystem::create_directories(dir);
    std::vector<float> ref(reference.begin(), reference.end()), diff(actual.size());
    for (size_t i = 0; i < actual.size() && i < reference.size(); ++i)
        diff[i] = float(std::abs(actual[i] - reference[i]) * 10);
    for (size_t i = 3; i < diff.size(); i += 4) diff[i] = 1;
    render::writeExr((dir / "actual.exr").string(), w, h, actual, {});
    render::writeExr((dir / "reference.exr").string(), w, h, ref, {});
    render::writeExr((dir / "diff_x10.exr").string(), w, h, diff, {});
    return dir.string();
}

}  // namespace svi::test
