// Shared by the fuzz harnesses: the importers and the store take paths, so
// each input is written to a file of a per-process scratch folder first
// (under /dev/shm when there is one: a write per execution stays in memory).
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "sparse/slab_source.h"

namespace svi::fuzz {

inline std::string scratchDir() {
    static const std::string dir = [] {
        namespace fs = std::filesystem;
        const fs::path base = fs::is_directory("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
        fs::path d = base / ("svi-fuzz-" + std::to_string(::getpid()));
        fs::create_directories(d);
        static const std::string removeAtExit = d.string();
        std::atexit([] {
            std::error_code ec;
            std::filesystem::remove_all(removeAtExit, ec);
        });
        return d.string();
    }();
    return dir;
}

/// Writes the input to `name` in the scratch folder and returns its path.
inline std::string writeInput(const uint8_t* data, size_t size, const std::string& name) {
    const std::string path = scratchDir() + "/" + name;
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) std::abort();
    if (size && std::fwrite(data, 1, size, f) != size) std::abort();
    std::fclose(f);
    return path;
}

/// Volumes larger than this are opened (every header field is parsed and
/// checked) but their voxels are not read: a header may declare gigabytes
/// in a few bytes, and reading them would only measure the allocator.
constexpr uint64_t kMaxReadVoxels = uint64_t(1) << 20;

/// Reads the whole payload slice by slice (the last read also runs the
/// stream's end checks: trailing data, gzip trailers), when it is small.
inline void readPayload(sparse::SlabSource& source) {
    const sparse::VolumeInfo& info = source.info();
    if (sparse::voxelCount(info.dims) > kMaxReadVoxels) return;
    std::vector<std::byte> slice(info.dims[0] * info.dims[1] * sparse::bytesOf(info.type));
    while (source.remainingSlices() > 0) source.readSlices(1, slice);
}

}  // namespace svi::fuzz
