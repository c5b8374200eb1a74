#include "test_util.h"

#include "sparse/scenes.h"

#include <array>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

extern char** environ;

namespace svi::test {

ScratchDir::ScratchDir() {
    std::random_device rd;
    auto base = std::filesystem::temp_directory_path();
    for (int i = 0; i < 100; ++i) {
        auto p = base / ("svi-test-" + std::to_string(rd()));
        if (std::filesystem::create_directory(p)) { path_ = p; return; }
    }
    throw std::runtime_error("cannot create a scratch folder");
}

ScratchDir::~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
}

CommandResult runSvi(const std::vector<std::string>& args) {
    int fds[2];
    if (pipe(fds) != 0) throw std::runtime_error("pipe failed");
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&actions, fds[1], 1);
    posix_spawn_file_actions_adddup2(&actions, fds[1], 2);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    std::vector<std::string> argv{SVI_BINARY};
    argv.insert(argv.end(), args.begin(), args.end());
    std::vector<char*> cargv;
    for (auto& a : argv) cargv.push_back(a.data());
    cargv.push_back(nullptr);
    pid_t pid;
    const int rc = posix_spawn(&pid, SVI_BINARY, &actions, nullptr, cargv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    if (rc != 0) { close(fds[0]); throw std::runtime_error("cannot start " SVI_BINARY); }
    CommandResult r;
    std::array<char, 4096> buf;
    ssize_t n;
    while ((n = read(fds[0], buf.data(), buf.size())) > 0) r.output.append(buf.data(), size_t(n));
    close(fds[0]);
    int status = 0;
    struct rusage ru {};
    wait4(pid, &status, 0, &ru);
    r.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    r.peakRssBytes = uint64_t(ru.ru_maxrss) * 1024;  // Linux reports KiB
    return r;
}

std::string sharedData(const std::string& relative) {
    std::filesystem::path p = std::filesystem::path(SVI_SHARED_DATA) / relative;
    return std::filesystem::exists(p) ? p.string() : std::string();
}

void writeFile(const std::string& path, const std::string& bytes) {
    std::ofstream f(path, std::ios::binary);
    f.write(bytes.data(), std::streamsize(bytes.size()));
    if (!f) throw std::runtime_error("cannot write " + path);
}

std::string readFile(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    std::ostringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

std::unique_ptr<sparse::Store> corruptCopy(const std::string& from, const std::string& to) {
    std::string bytes = readFile(from);
    for (size_t i = bytes.size() / 3; i < bytes.size() / 3 + 64; ++i) bytes[i] = char(bytes[i] ^ 0x5a);
    writeFile(to, bytes);
    return sparse::Store::open(to);
}

std::unique_ptr<sparse::Store> writeScene(const ScratchDir& dir, const std::string& scene, uint64_t size, uint32_t brick,
                                          const std::string& name) {
    auto src = sparse::makeScene(scene, size);
    sparse::WriteOptions wo;
    wo.brickSize = brick;
    sparse::writeStore(*src, dir.file(name), wo);
    return sparse::Store::open(dir.file(name));
}

}  // namespace svi::test
