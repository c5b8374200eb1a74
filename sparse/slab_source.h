// SlabSource: what every importer and procedural scene yields. Voxels come in
// z-slices, front to back, so a conversion never needs the whole volume.
#pragma once

#include <cstddef>
#include <memory>
#include <span>

#include "sparse/types.h"

namespace svi::sparse {

class SlabSource {
public:
    virtual ~SlabSource() = default;

    virtual const VolumeInfo& info() const = 0;

    /// Reads the next `count` z-slices into `out`, x fastest, then y, then z,
    /// in info().type and host byte order. `out.size()` must equal
    /// count * dims.x * dims.y * bytesOf(type). Throws InputError when the
    /// source turns out malformed (truncated data, bad compression).
    virtual void readSlices(uint64_t count, std::span<std::byte> out) = 0;

    /// Slices not yet read.
    uint64_t remainingSlices() const { return info().dims[2] - slicesRead_; }

protected:
    uint64_t slicesRead_ = 0;  // implementations advance it in readSlices
};

/// A source over voxels already in memory (tests, the in-memory reference path).
std::unique_ptr<SlabSource> memorySource(VolumeInfo info, std::span<const std::byte> voxels);

}  // namespace svi::sparse
