#include "gpu_fixture.h"

#include <filesystem>

#include "render/image_io.h"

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

void GpuTest::SetUp() {
    std::string why;
    ctx_ = sharedContext(&why);
    if (!ctx_) GTEST_SKIP() << "no usable Vulkan device: " << why;
    messagesBefore_ = ctx_->validationMessages().size();
}

void GpuTest::TearDown() {
    if (!ctx_) return;
    auto m = ctx_->validationMessages();
    for (size_t i = messagesBefore_; i < m.size(); ++i) ADD_FAILURE() << "validation layer: " << m[i];
}

std::unique_ptr<sparse::Store> GpuTest::sceneStore(const std::string& scene, uint64_t size, uint32_t brickSize) {
    auto src = sparse::makeScene(scene, size);
    std::string path = scratch_.file(scene + "-" + std::to_string(size) + "-b" + std::to_string(brickSize) + ".vdb");
    sparse::WriteOptions wo;
    wo.brickSize = brickSize;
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
