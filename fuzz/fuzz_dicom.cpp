// Fuzzes the dicom importer: header parsing, then the payload of small volumes.
#include "fuzz/importer_harness.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    return svi::fuzz::fuzzImporter(data, size, "dicom", "input.dcm");
}
