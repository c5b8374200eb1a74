// svi generate SCENE OUT [--size N]: a procedural scene, as a store (.vdb)
// or as a headerless raw file (.raw) for conversion tests.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "cli_common.h"
#include "sparse/atomic_file.h"
#include "sparse/errors.h"
#include "sparse/scenes.h"
#include "sparse/store.h"

namespace svi::cli {

namespace {

struct GenerateArgs {
    std::string scene, output, memory;
    uint64_t size = 0;
    uint32_t brick = 32;
    bool list = false;
};

/// Raw output appears only when complete too (sparse::AtomicFile), so an
/// interrupted run leaves nothing that looks complete.
void writeRaw(sparse::SlabSource& src, const std::string& path, Progress& progress) {
    const auto& vi = src.info();
    removeOnInterrupt(sparse::partialPathFor(path));
    sparse::AtomicFile file(path);
    const uint64_t slice = vi.dims[0] * vi.dims[1] * sparse::bytesOf(vi.type);
    const uint64_t perRead = std::max<uint64_t>(1, (uint64_t(64) << 20) / slice);
    std::vector<std::byte> buf;
    try {
        for (uint64_t z = 0; z < vi.dims[2];) {
            const uint64_t n = std::min(perRead, vi.dims[2] - z);
            buf.resize(n * slice);
            src.readSlices(n, buf);
            file.stream().write(reinterpret_cast<const char*>(buf.data()), std::streamsize(buf.size()));
            z += n;
            progress.update(z);
        }
    } catch (const std::ios_base::failure&) {
        throw IoError("writing " + path + " failed: " + std::strerror(errno));
    }
    file.commit();
}

int runGenerate(const GenerateArgs& a) {
    if (a.list || a.scene.empty()) {
        for (const auto& s : sparse::scenes())
            std::printf("%-16s %s (default size %llu)\n", s.name.c_str(), s.summary.c_str(), (unsigned long long)s.defaultSize);
        return a.list ? kOk : kBadInput;
    }
    if (a.output.empty()) throw InputError("", "OUT", "an output file (.vdb store or .raw) is required");
    uint64_t size = a.size;
    if (size == 0)
        for (const auto& s : sparse::scenes())
            if (s.name == a.scene) size = s.defaultSize;
    auto src = sparse::makeScene(a.scene, size ? size : 128);
    const auto& vi = src->info();
    Progress progress("generating " + a.scene, vi.dims[2], "slices");
    const std::string geometry = std::to_string(vi.dims[0]) + "x" + std::to_string(vi.dims[1]) + "x" +
                                 std::to_string(vi.dims[2]) + " " + std::string(sparse::nameOf(vi.type));
    if (a.output.size() > 4 && a.output.substr(a.output.size() - 4) == ".raw") {
        writeRaw(*src, a.output, progress);
        progress.finish(a.output + ": " + geometry + " raw (convert with --dims " + std::to_string(vi.dims[0]) + "," +
                        std::to_string(vi.dims[1]) + "," + std::to_string(vi.dims[2]) + " --type " +
                        std::string(sparse::nameOf(vi.type)) + ")");
        return kOk;
    }
    sparse::WriteOptions wo;
    wo.brickSize = a.brick;
    if (!a.memory.empty()) wo.memoryBytes = sparse::parseByteSize(a.memory, "--memory");
    wo.progress = [&](uint64_t done, uint64_t) { progress.update(done); };
    removeOnInterrupt(sparse::partialPathFor(a.output));
    const auto summary = sparse::writeStore(*src, a.output, wo);
    uint64_t stored = 0, total = 0;
    for (const auto& l : summary.info.levels) { stored += l.storedBricks; total += l.totalBricks; }
    progress.finish(a.output + ": " + geometry + ", " + std::to_string(summary.info.levels.size()) + " levels, " +
                    std::to_string(stored) + " of " + std::to_string(total) + " bricks stored, " +
                    sparse::formatBytes(summary.info.fileBytes));
    return kOk;
}

}  // namespace

void addGenerate(CLI::App& app, Commands& commands) {
    auto a = std::make_shared<GenerateArgs>();
    auto* c = app.add_subcommand("generate", "Generate a deterministic procedural scene as a store or raw file");
    c->add_option("SCENE", a->scene, "phantom | cloud | marschner-lobb | thin | sparse");
    c->add_option("OUT", a->output, "Output: a .vdb store, or a .raw file of the voxels");
    c->add_option("--size", a->size, "voxels along each axis (default: per scene)");
    c->add_option("--brick", a->brick, "brick size of the store: 8|16|32|64")->capture_default_str();
    c->add_option("--memory", a->memory, "working-memory budget, e.g. 512M");
    c->add_flag("--list", a->list, "list the scenes");
    commands.push_back({c, [a] { return runGenerate(*a); }});
}

}  // namespace svi::cli
