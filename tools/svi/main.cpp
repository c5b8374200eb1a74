// svi: one binary, one subcommand per job. Each subcommand lives in its own
// cmd_*.cpp and registers itself below; errors map to exit codes here.
#include <openvdb/Exceptions.h>

#include <malloc.h>

#include <cstdio>
#include <exception>

#include "cli_common.h"
#include "sparse/errors.h"

int main(int argc, char** argv) {
    using namespace svi::cli;
    // glibc gives each thread that contends for the heap an arena of its own,
    // so the resident set outside the --memory ledger grew with how the host
    // cache's loaders and the driver's threads happened to overlap (18 MiB
    // more under a loaded machine, measured). Two arenas keep it steady.
    mallopt(M_ARENA_MAX, 2);
    CLI::App app{"svi: sparse volume illumination. Converts volumes into a sparse multiresolution brick store "
                 "and renders them."};
    app.require_subcommand(1);
    app.set_version_flag("--version", "svi 0.1.0");
    Commands commands;
    addConvert(app, commands);
    addInfo(app, commands);
    addGenerate(app, commands);
    addCompare(app, commands);
    addExport(app, commands);
    addRender(app, commands);
    addBench(app, commands);

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e);
        return code == 0 ? kOk : kBadInput;
    }
    try {
        for (const Command& c : commands)
            if (c.app->parsed()) return c.run();
        return kBadInput;
    } catch (const svi::InputError& e) {
        std::fprintf(stderr, "svi: error: %s\n", e.what());
        return kBadInput;
    } catch (const svi::IoError& e) {
        std::fprintf(stderr, "svi: failed: %s\n", e.what());
        return kFailure;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "svi: failed: %s\n", e.what());
        return kFailure;
    }
}
