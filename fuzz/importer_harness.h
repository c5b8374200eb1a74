// One harness per importer: the input is opened with its format forced (so
// every input reaches that importer's header parser), then the payload is
// read when the volume is small. Bad input must end in an InputError (or an
// IoError); any other exception escapes and libFuzzer reports it.
#pragma once

#include "fuzz/fuzz_input.h"
#include "sparse/errors.h"
#include "sparse/importers.h"

namespace svi::fuzz {

inline int fuzzImporter(const uint8_t* data, size_t size, const char* format, const char* fileName) {
    const std::string path = writeInput(data, size, fileName);
    sparse::ImportOptions opts;
    opts.format = format;
    try {
        auto source = sparse::openVolume(path, opts);
        readPayload(*source);
    } catch (const InputError&) {
    } catch (const IoError&) {
    }
    return 0;
}

}  // namespace svi::fuzz
