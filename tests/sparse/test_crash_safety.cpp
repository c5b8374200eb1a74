// Output that survives being killed: sparse::AtomicFile, and `svi convert`
// killed with SIGKILL at random points (docs/store-format.md, "Writing").
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "sparse/atomic_file.h"
#include "sparse/store.h"
#include "../test_util.h"

extern char** environ;

namespace svi {
namespace {

namespace fs = std::filesystem;
using sparse::AtomicFile;

std::vector<std::string> partials(const fs::path& dir) {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.path().filename().string().find(".partial-") != std::string::npos) out.push_back(e.path().string());
    return out;
}

/// Forks a child that opens an AtomicFile for `target`, writes and is killed
/// before committing; returns the child's pid.
pid_t writeAndDie(const std::string& target, AtomicFile::Mode mode) {
    const pid_t pid = fork();
    if (pid == 0) {
        AtomicFile f(target, mode);
        f.stream() << std::string(1 << 20, 'x');
        f.stream().flush();
        raise(SIGKILL);
    }
    int status = 0;
    waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFSIGNALED(status));
    return pid;
}

TEST(AtomicFile, KilledUnnamedWriterLeavesNothing) {
    test::ScratchDir dir;
    test::writeFile(dir.file("t.bin"), "previous");
    writeAndDie(dir.file("t.bin"), AtomicFile::Mode::Unnamed);
    EXPECT_TRUE(partials(dir.path()).empty());
    EXPECT_EQ(test::readFile(dir.file("t.bin")), "previous");
}

TEST(AtomicFile, KilledNamedWriterIsRemovedByTheNextRun) {
    test::ScratchDir dir;
    writeAndDie(dir.file("t.bin"), AtomicFile::Mode::Named);
    ASSERT_EQ(partials(dir.path()).size(), 1u) << "the fallback leaves its partial behind";
    {
        AtomicFile next(dir.file("t.bin"));
        EXPECT_TRUE(partials(dir.path()).empty()) << "the next writer in the folder removes it";
        next.stream() << "new";
        next.commit();
    }
    EXPECT_EQ(test::readFile(dir.file("t.bin")), "new");
    EXPECT_TRUE(partials(dir.path()).empty());
}

TEST(AtomicFile, ALiveWritersPartialIsKept) {
    test::ScratchDir dir;
    AtomicFile live(dir.file("t.bin"), AtomicFile::Mode::Named);
    live.stream() << "being written";
    live.stream().flush();
    const pid_t pid = fork();
    if (pid == 0) _exit(sparse::removeStalePartials(dir.path().string()));
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0) << "another process removed a partial whose writer lives";
    ASSERT_EQ(partials(dir.path()).size(), 1u);
    live.commit();
    EXPECT_EQ(test::readFile(dir.file("t.bin")), "being written");
}

TEST(AtomicFile, UncommittedLeavesTheTargetAsItWas) {
    test::ScratchDir dir;
    test::writeFile(dir.file("t.bin"), "previous");
    for (auto mode : {AtomicFile::Mode::Unnamed, AtomicFile::Mode::Named}) {
        AtomicFile f(dir.file("t.bin"), mode);
        f.stream() << "half";
    }
    EXPECT_EQ(test::readFile(dir.file("t.bin")), "previous");
    EXPECT_TRUE(partials(dir.path()).empty());
}

pid_t spawnSvi(const std::vector<std::string>& args) {
    std::vector<std::string> argv{SVI_BINARY};
    argv.insert(argv.end(), args.begin(), args.end());
    std::vector<char*> cargs;
    for (auto& a : argv) cargs.push_back(a.data());
    cargs.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    pid_t pid = -1;
    EXPECT_EQ(posix_spawn(&pid, cargs[0], &fa, nullptr, cargs.data(), environ), 0);
    posix_spawn_file_actions_destroy(&fa);
    return pid;
}

// The check: 50 conversions killed with SIGKILL at random points,
// from before the output is opened to after the rename. Half start with no
// target, half with an older store there. After each kill the target is what
// it was before (absent, or the older store byte for byte and valid) or the
// whole new store; and after the next run no partial file is left.
TEST(CrashSafety, KilledConversionsLeaveThePreviousStoreOrTheWholeNewOne) {
    test::ScratchDir dir;
    const std::string src = dir.file("src.raw"), target = dir.file("out.vdb");
    ASSERT_EQ(test::runSvi({"generate", "phantom", src, "--size", "256"}).exitCode, 0);
    ASSERT_EQ(test::runSvi({"generate", "phantom", dir.file("old.vdb"), "--size", "40"}).exitCode, 0);
    const std::vector<std::string> convert{"convert", src, target, "--dims", "256,256,256", "--type", "u8",
                                           "--brick", "16"};
    auto t0 = std::chrono::steady_clock::now();
    ASSERT_EQ(test::runSvi(convert).exitCode, 0);
    const double full = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    fs::rename(target, dir.file("whole.vdb"));
    const auto whole = sparse::Store::open(dir.file("whole.vdb"));
    const std::string older = test::readFile(dir.file("old.vdb"));
    // A new store, complete: it opens and holds what an uninterrupted run
    // wrote (bytes differ: every OpenVDB file carries a fresh UUID).
    const auto isWhole = [&] {
        try {
            return !sparse::firstDifference(*sparse::Store::open(target), *whole).has_value();
        } catch (const std::exception&) {
            return false;
        }
    };

    std::mt19937 rng(20261215);
    std::uniform_real_distribution<double> when(0, 1.2 * full);
    int keptPrevious = 0, finished = 0, partialsSeen = 0;
    for (int kill = 0; kill < 50; ++kill) {
        const bool hadOlder = kill % 2 == 1;
        fs::remove(target);
        if (hadOlder) fs::copy_file(dir.file("old.vdb"), target);
        const pid_t pid = spawnSvi(convert);
        std::this_thread::sleep_for(std::chrono::duration<double>(when(rng)));
        ::kill(pid, SIGKILL);
        int status = 0;
        waitpid(pid, &status, 0);
        partialsSeen += int(partials(dir.path()).size());
        if (fs::exists(target) && test::readFile(target) != older) {
            ASSERT_TRUE(isWhole()) << "kill " << kill << ": the target is neither the previous store nor the new one";
            ++finished;
            continue;
        }
        ++keptPrevious;
        ASSERT_EQ(fs::exists(target), hadOlder) << "kill " << kill;
        if (hadOlder) {
            ASSERT_EQ(test::readFile(target), older) << "kill " << kill << ": the older store changed";
            EXPECT_NO_THROW(sparse::Store::open(target));
        }
    }
    ASSERT_EQ(test::runSvi(convert).exitCode, 0);
    EXPECT_TRUE(partials(dir.path()).empty()) << "a partial file survived the next run";
    EXPECT_TRUE(isWhole());
    std::printf("50 kills over %.2f s conversions: %d left the previous target, %d the whole new store; "
                "%d partial files seen after kills\n",
                full, keptPrevious, finished, partialsSeen);
    EXPECT_GT(keptPrevious, 10) << "the kills should mostly land before the rename";
}

// `svi render` without a store converts the default scene into a temporary
// store. Killed while rendering, it leaves that store behind; the next svi
// writing in that folder removes it (and never a live render's).
TEST(CrashSafety, AKilledRendersTemporaryStoreIsRemovedByTheNextRun) {
    test::ScratchDir dir;
    setenv("TMPDIR", dir.path().c_str(), 1);
    const pid_t pid = spawnSvi({"render", "-o", dir.file("x.png"), "--size", "512x512"});
    const auto temporary = [&] {
        std::vector<std::string> out;
        for (const auto& e : fs::directory_iterator(dir.path()))
            if (e.path().filename().string().starts_with(".svi-default-scene.vdb.partial-")) out.push_back(e.path());
        return out;
    };
    for (int i = 0; i < 600 && temporary().empty(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    ASSERT_EQ(temporary().size(), 1u) << "the render did not write its temporary store";
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const auto live = test::runSvi({"generate", "phantom", dir.file("g.vdb"), "--size", "16"});
    EXPECT_EQ(temporary().size(), 1u) << "a live render's store was removed";
    ::kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the render finished before it was killed";
    EXPECT_EQ(temporary().size(), 1u);
    const auto next = test::runSvi({"generate", "phantom", dir.file("g.vdb"), "--size", "16"});
    ASSERT_EQ(next.exitCode, 0) << next.output;
    EXPECT_TRUE(temporary().empty()) << "the killed render's store survived the next run";
    unsetenv("TMPDIR");
}

}  // namespace
}  // namespace svi
