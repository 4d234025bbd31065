#include "cloudbake/progress.h"

#include "cloudbake/error.h"
#include "cloudbake/strings.h"

#include <cstdio>
#include <cstdlib>
#include <string>
#include <unistd.h>

namespace cloudbake {

bool stderrIsTerminal() { return ::isatty(STDERR_FILENO) == 1; }

namespace {
// CLOUDBAKE_PROGRESS=lines: progress for another program reading stderr through a pipe
// (the Blender add-on), one "LABEL: progress N%" line each time N changes, at most ~10 a
// second, instead of the terminal's bar.
bool progressLines()
{
    const char* v = std::getenv("CLOUDBAKE_PROGRESS");
    return v && std::string(v) == "lines";
}
} // namespace

bool progressShown() { return stderrIsTerminal() || progressLines(); }

Progress::Progress(std::string label, uint64_t total, bool quiet, ProgressSink* sink)
    : mLabel(std::move(label)), mTotal(total ? total : 1), mSink(sink), mLines(!quiet && progressLines()),
      mDraw(!quiet && (mLines || stderrIsTerminal())), mStart(std::chrono::steady_clock::now())
{
}

Progress::~Progress() { finish(); }

double Progress::elapsedSeconds() const
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - mStart).count();
}

void Progress::advance(uint64_t n)
{
    const uint64_t done = mDone.fetch_add(n) + n;
    if (mSink) {
        mSink->done.fetch_add(n);
        if (mSink->stop.load(std::memory_order_relaxed)) throw Error(ExitCode::Interrupted, "interrupted");
    }
    if (!mDraw) return;
    const int64_t nowMs = int64_t(elapsedSeconds() * 1000.0);
    int64_t last = mLastDrawMs.load();
    if (nowMs - last < 100) return;
    if (!mLastDrawMs.compare_exchange_strong(last, nowMs)) return;
    draw(done, false);
}

void Progress::finish()
{
    if (mFinished) return;
    mFinished = true;
    if (mDraw) {
        draw(mTotal, true);
        if (!mLines) std::fputc('\n', stderr);
    }
}

void Progress::draw(uint64_t done, bool final)
{
    std::lock_guard<std::mutex> lock(mMutex);
    if (done > mTotal) done = mTotal;
    const double frac = double(done) / double(mTotal);
    if (mLines) {
        const int percent = int(frac * 100.0);
        if (percent == mLastPercent) return;
        mLastPercent = percent;
        std::fprintf(stderr, "%s: progress %d%%\n", mLabel.c_str(), percent);
        std::fflush(stderr);
        return;
    }
    const double t = elapsedSeconds();
    constexpr int width = 30;
    const int fill = int(frac * width + 0.5);
    std::string bar(size_t(fill), '#');
    bar.resize(width, '.');
    std::string eta = final ? formatSeconds(t) : (frac > 0.01 ? "ETA " + formatSeconds(t * (1.0 - frac) / frac) : "ETA --");
    std::fprintf(stderr, "\r%s [%s] %3d%% %s   ", mLabel.c_str(), bar.c_str(), int(frac * 100.0 + 0.5), eta.c_str());
    std::fflush(stderr);
}

void summary(const char* program, bool quiet, const std::string& line)
{
    if (!quiet) std::fprintf(stderr, "%s: %s\n", program, line.c_str());
}

} // namespace cloudbake
