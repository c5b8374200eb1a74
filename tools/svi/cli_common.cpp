#include "cli_common.h"

#include <sys/resource.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

namespace svi::cli {

Progress::Progress(std::string what, uint64_t total, std::string unit)
    : what_(std::move(what)), unit_(std::move(unit)), total_(total), tty_(isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()), lastDraw_(start_) {}

void Progress::update(uint64_t done) {
    if (!tty_) return;
    const auto now = std::chrono::steady_clock::now();
    if (done < total_ && now - lastDraw_ < std::chrono::milliseconds(100)) return;
    lastDraw_ = now;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double frac = total_ ? double(done) / double(total_) : 1.0;
    const double rate = elapsed > 0 ? double(done) / elapsed : 0;
    const double left = rate > 0 ? double(total_ - done) / rate : 0;
    constexpr int width = 30;
    const int filled = int(frac * width);
    // Byte counts show as MB so the rate reads as throughput of source data.
    const bool bytes = unit_ == "B";
    std::fprintf(stderr, "\r%s [%.*s%*s] %3.0f%%  %.1f %s/s  %s left   ", what_.c_str(), filled,
                 "##############################", width - filled, "", frac * 100, bytes ? rate / 1e6 : rate,
                 bytes ? "MB" : unit_.c_str(), formatSeconds(left).c_str());
    std::fflush(stderr);
}

void Progress::finish(const std::string& summary) {
    if (tty_) std::fprintf(stderr, "\r\033[K");
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    std::fprintf(stderr, "%s (%s)\n", summary.c_str(), formatSeconds(elapsed).c_str());
}

std::string formatSeconds(double s) {
    char buf[64];
    if (s < 60) std::snprintf(buf, sizeof buf, "%.1f s", s);
    else std::snprintf(buf, sizeof buf, "%d min %d s", int(s / 60), int(s) % 60);
    return buf;
}

namespace {
// Partial output of the running command. The handler may only make
// async-signal-safe calls: unlink, signal, raise.
char gPartial[4096];

void onSignal(int sig) {
    if (gPartial[0]) unlink(gPartial);
    std::signal(sig, SIG_DFL);
    std::raise(sig);
}
}  // namespace

void removeOnInterrupt(const std::string& path) {
    std::snprintf(gPartial, sizeof gPartial, "%s", path.c_str());
    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);
    std::signal(SIGHUP, onSignal);
}

uint64_t peakResidentBytes() {
    std::ifstream status("/proc/self/status");
    std::string line;
    while (std::getline(status, line))
        if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024;  // "VmHWM:   1234 kB"
    struct rusage ru {};
    ::getrusage(RUSAGE_SELF, &ru);
    return uint64_t(ru.ru_maxrss) * 1024;
}

}  // namespace svi::cli
