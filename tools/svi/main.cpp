// svi: one binary, one subcommand per job. Each subcommand lives in its own
// cmd_*.cpp and registers itself below; errors map to exit codes here.
#include <openvdb/Exceptions.h>

#include <cstdio>
#include <exception>

#include "cli_common.h"
#include "sparse/errors.h"

int main(int argc, char** argv) {
    using namespace svi::cli;
    CLI::App app{"svi: sparse volume illumination. Converts volumes into a sparse multiresolution brick store "
                 "and renders them."};
    app.require_subcommand(1);
    app.set_version_flag("--version", "svi 0.1.0");
    Commands commands;
    addConvert(app, commands);
    addInfo(app, commands);
    addGenerate(app, commands);
    addCompare(app, commands);
    addRender(app, commands);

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
