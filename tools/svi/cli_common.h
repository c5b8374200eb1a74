// Shared pieces of the svi subcommands: registration, progress display,
// exit codes, and removal of partial output when interrupted.
#pragma once

#include <CLI/CLI.hpp>

#include <chrono>
#include <functional>
#include <string>
#include <vector>

namespace svi::cli {

/// Exit codes (DESIGN.md): 0 success, 1 failure while working, 2 bad input or usage.
enum Exit { kOk = 0, kFailure = 1, kBadInput = 2 };

/// A subcommand: its CLI11 node and what runs when it was chosen.
struct Command {
    CLI::App* app;
    std::function<int()> run;
};
using Commands = std::vector<Command>;

// Each subcommand file defines one of these; main.cpp calls them all.
void addConvert(CLI::App&, Commands&);
void addInfo(CLI::App&, Commands&);
void addGenerate(CLI::App&, Commands&);
void addCompare(CLI::App&, Commands&);
void addRender(CLI::App&, Commands&);
void addExport(CLI::App&, Commands&);
void addBench(CLI::App&, Commands&);

/// A progress bar with rate and time left on a terminal; silent otherwise.
/// finish() prints a one-line summary either way.
class Progress {
public:
    Progress(std::string what, uint64_t total, std::string unit);
    void update(uint64_t done);
    void finish(const std::string& summary);

private:
    std::string what_, unit_;
    uint64_t total_;
    bool tty_;
    std::chrono::steady_clock::time_point start_, lastDraw_;
};

/// A partial output file of the running command that must vanish if the
/// command is interrupted (SIGINT/SIGTERM/SIGHUP); on errors the writer
/// removes it itself.
void removeOnInterrupt(const std::string& path);

/// "1.5 s", "2 min 3 s".
std::string formatSeconds(double s);

/// Peak resident set of this process image: VmHWM of /proc/self/status.
/// Not getrusage's ru_maxrss, which Linux carries across execve: a process
/// spawned by a large one would report its parent's peak.
uint64_t peakResidentBytes();

}  // namespace svi::cli
