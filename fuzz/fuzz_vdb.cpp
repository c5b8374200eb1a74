// Fuzzes the OpenVDB importer: the file, its grids and their transforms,
// then the payload of small volumes.
#include <tbb/global_control.h>

#include "fuzz/importer_harness.h"

// One thread: OpenVDB's tools run on TBB, and a fuzzing job gets one core.
static tbb::global_control oneThread(tbb::global_control::max_allowed_parallelism, 1);

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    return svi::fuzz::fuzzImporter(data, size, "vdb", "input.vdb");
}
