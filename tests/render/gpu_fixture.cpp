#include "gpu_fixture.h"

namespace svi::test {

render::Context* sharedContext(std::string* whyNot) {
    static std::string error;
    static std::unique_ptr<render::Context> ctx = [] {
        render::ContextOptions o;
        o.validation = true;
        auto r = render::Context::create(o);
        if (!r) {
            error = r.error().text();
            return std::unique_ptr<render::Context>();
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

}  // namespace svi::test
