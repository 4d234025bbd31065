#include "cloudbake/signals.h"

#include <atomic>
#include <csignal>
#include <cstring>
#include <unistd.h>

namespace cloudbake {
namespace {

constexpr int kSlots = 16;
constexpr int kMaxPath = 4096;
char gPaths[kSlots][kMaxPath];
std::atomic<bool> gUsed[kSlots];
std::atomic<InterruptReport> gReport{nullptr};

extern "C" void onSignal(int sig)
{
    // Only async-signal-safe calls here.
    for (int i = 0; i < kSlots; ++i) {
        if (gUsed[i].load(std::memory_order_acquire)) ::unlink(gPaths[i]);
    }
    if (InterruptReport report = gReport.load(std::memory_order_acquire)) report(2);
    _exit(128 + sig);
}

} // namespace

void installSignalHandlers()
{
    struct sigaction sa;
    std::memset(&sa, 0, sizeof sa);
    sa.sa_handler = onSignal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    sigaction(SIGHUP, &sa, nullptr);
    // A full disk under RLIMIT_FSIZE raises SIGXFSZ; ignore it so write() fails with EFBIG.
    signal(SIGXFSZ, SIG_IGN);
    signal(SIGPIPE, SIG_IGN);
}

int registerTempPath(const char* path)
{
    if (std::strlen(path) >= size_t(kMaxPath)) return -1;
    for (int i = 0; i < kSlots; ++i) {
        bool expected = false;
        // Claim the slot only after its text is written: write, then publish.
        if (!gUsed[i].load()) {
            std::strncpy(gPaths[i], path, kMaxPath - 1);
            gPaths[i][kMaxPath - 1] = '\0';
            if (gUsed[i].compare_exchange_strong(expected, true, std::memory_order_release)) return i;
        }
    }
    return -1;
}

void setInterruptReport(InterruptReport report) { gReport.store(report, std::memory_order_release); }

void unregisterTempPath(int slot)
{
    if (slot >= 0 && slot < kSlots) gUsed[slot].store(false, std::memory_order_release);
}

} // namespace cloudbake
