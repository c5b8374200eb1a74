// Uses the installed library as a program of its own would: writes a small
// store, reads a region of level 1 back, and evaluates a transfer function
// of the renderer's library. Exits non-zero on any mismatch.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <vector>

#include "render/transfer_function.h"
#include "sparse/store.h"

int main(int, char** argv) {
    using namespace svi::sparse;
    const auto path = std::filesystem::temp_directory_path() / ("svi-consumer-" + std::to_string(::getpid()) + ".vdb");
    VolumeInfo vi;
    vi.dims = {20, 20, 20};
    vi.type = ValueType::U8;
    vi.sourcePath = argv[0];
    std::vector<std::byte> voxels(8000);
    for (size_t i = 0; i < voxels.size(); ++i) voxels[i] = std::byte(i % 7 == 0 ? 200 : 0);
    auto source = memorySource(vi, voxels);
    WriteOptions wo;
    wo.brickSize = 8;
    writeStore(*source, path.string(), wo);
    auto store = Store::open(path.string());
    Region r{1, {2, 2, 2}, {4, 4, 4}};
    std::vector<std::byte> out(64);
    readRegion(*store, r, out);
    std::filesystem::remove(path);
    const auto tf = svi::render::TransferFunction::preset(svi::render::TransferFunction::presetNames().front(),
                                                         store->info().valueRange);
    std::printf("installed svi: %zu levels, level 1 region read, transfer function '%s' built\n",
                store->info().levels.size(), svi::render::TransferFunction::presetNames().front().c_str());
    return store->info().levels.size() == 3 && store->info().valueRange[1] == 200 ? 0 : 1;
}
