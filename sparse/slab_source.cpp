#include "sparse/slab_source.h"

#include <cstring>
#include <stdexcept>

namespace svi::sparse {

namespace {
class MemorySource final : public SlabSource {
public:
    MemorySource(VolumeInfo info, std::span<const std::byte> voxels) : info_(std::move(info)), voxels_(voxels) {
        if (voxels_.size() != voxelCount(info_.dims) * bytesOf(info_.type))
            throw std::invalid_argument("memorySource: buffer size does not match dims x type");
    }
    const VolumeInfo& info() const override { return info_; }
    void readSlices(uint64_t count, std::span<std::byte> out) override {
        const uint64_t slice = info_.dims[0] * info_.dims[1] * bytesOf(info_.type);
        if (count > remainingSlices() || out.size() != count * slice)
            throw std::invalid_argument("memorySource: read past the end or wrong buffer size");
        std::memcpy(out.data(), voxels_.data() + slicesRead_ * slice, count * slice);
        slicesRead_ += count;
    }

private:
    VolumeInfo info_;
    std::span<const std::byte> voxels_;
};
}  // namespace

std::unique_ptr<SlabSource> memorySource(VolumeInfo info, std::span<const std::byte> voxels) {
    return std::make_unique<MemorySource>(std::move(info), voxels);
}

}  // namespace svi::sparse
