// Helpers shared by the test executables: scratch folders, running the svi
// binary, locating the shared data sets.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "sparse/store.h"

namespace svi::test {

/// A fresh folder removed (with its contents) when the object goes away.
class ScratchDir {
public:
    ScratchDir();
    ~ScratchDir();
    ScratchDir(const ScratchDir&) = delete;
    ScratchDir& operator=(const ScratchDir&) = delete;
    const std::filesystem::path& path() const { return path_; }
    std::string file(const std::string& name) const { return (path_ / name).string(); }

private:
    std::filesystem::path path_;
};

struct CommandResult {
    int exitCode = -1;
    std::string output;       // stdout and stderr together
    // The child's maximum resident set (wait4). Linux carries ru_maxrss across
    // execve, so this is at least the test process's own peak when it spawned
    // the child: an upper bound, tight when the test holds little (one test
    // per process under ctest).
    uint64_t peakRssBytes = 0;
};

/// Runs the built svi binary with the given arguments (no shell).
CommandResult runSvi(const std::vector<std::string>& args);

/// Path of a file below ../shared/data, or empty when the folder is absent.
std::string sharedData(const std::string& relative);

void writeFile(const std::string& path, const std::string& bytes);
std::string readFile(const std::string& path);

/// Copies store `from` to `to` with 64 bytes flipped a third into the file
/// (inside some chunk grid's leaf data) and opens the copy.
std::unique_ptr<sparse::Store> corruptCopy(const std::string& from, const std::string& to);

/// Writes scene `scene` (sparse::makeScene) at size^3 as a store `name` in
/// `dir` with the given brick size, and opens it.
std::unique_ptr<sparse::Store> writeScene(const ScratchDir& dir, const std::string& scene, uint64_t size,
                                          uint32_t brick = 32, const std::string& name = "s.vdb");

}  // namespace svi::test
