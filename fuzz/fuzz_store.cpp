// Fuzzes the store reader: Store::open's validation, then everything a
// reader asks of an open store (info, the stored bricks of every level,
// their stats, a decode of each, the level histograms). Bad input must end
// in an InputError when opening and an IoError (CorruptBrick) when reading.
#include <tbb/global_control.h>

#include "fuzz/fuzz_input.h"
#include "sparse/errors.h"
#include "sparse/store.h"

static tbb::global_control oneThread(tbb::global_control::max_allowed_parallelism, 1);

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    using namespace svi::sparse;
    const std::string path = svi::fuzz::writeInput(data, size, "store.vdb");
    std::unique_ptr<Store> store;
    try {
        store = Store::open(path);
    } catch (const svi::InputError&) {
        return 0;
    } catch (const svi::IoError&) {
        return 0;
    }
    const StoreInfo& info = store->info();
    std::vector<std::byte> brick(info.brickBytes());
    for (uint32_t level = 0; level < info.levels.size(); ++level) {
        for (const BrickKey& key : store->storedBricks(level)) {
            if (!store->stats(key)) std::abort();  // a stored brick has stats
            try {
                store->read(key, brick);
            } catch (const svi::IoError&) {  // CorruptBrick
            }
        }
        try {
            store->read(BrickKey{level, 0, 0, 0}, brick);  // stored or not (background)
        } catch (const svi::IoError&) {
        }
        store->histogram(level, 16);
    }
    store->voxelToWorld(0, {1, 2, 3});
    return 0;
}
