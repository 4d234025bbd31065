// cloudbake/progress.h — a progress bar with ETA on a terminal, silence otherwise.
//
// The bar is drawn on stderr only when stderr is a TTY and not quiet; with the environment
// variable CLOUDBAKE_PROGRESS=lines, "LABEL: progress N%" lines instead, for programs that
// read stderr through a pipe (the Blender add-on's bake). advance() is
// thread-safe (an atomic counter) and redraws at most ~10 times a second. The caller
// prints its own one-line summary when done (summary() helps: only when not quiet).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace cloudbake {

// What a caller on another thread sees of a run in progress, and how it stops one (the Python
// module: it reports progress and checks for Ctrl-C on its own thread while the bake runs).
// Every Progress attached to the sink adds its advances to `done`; once `stop` is set the
// next advance() throws Error(Interrupted), which unwinds the bake (TBB cancels its other
// tasks) with nothing written.
struct ProgressSink {
    std::atomic<uint64_t> done{0};
    std::atomic<uint64_t> total{0};  // set by the run before its work starts
    std::atomic<bool> stop{false};
};

class Progress {
public:
    Progress(std::string label, uint64_t total, bool quiet, ProgressSink* sink = nullptr);
    ~Progress();
    void advance(uint64_t n = 1);
    void finish();
    double elapsedSeconds() const;
    bool drawing() const { return mDraw; }

private:
    void draw(uint64_t done, bool final);
    std::string mLabel;
    uint64_t mTotal;
    ProgressSink* mSink;
    bool mLines;  // CLOUDBAKE_PROGRESS=lines (progress.cpp)
    bool mDraw;
    int mLastPercent = -1;
    bool mFinished = false;
    std::atomic<uint64_t> mDone{0};
    std::atomic<int64_t> mLastDrawMs{-1000};
    std::mutex mMutex;
    std::chrono::steady_clock::time_point mStart;
};

// Print one summary line to stderr unless quiet ("cloudbake: wrote x.vdb: ...").
void summary(const char* program, bool quiet, const std::string& line);

// True when a Progress that is not quiet shows anything (a terminal, or CLOUDBAKE_PROGRESS=lines):
// callers skip the work of counting its total otherwise.
bool progressShown();

// True when stderr is a terminal.
bool stderrIsTerminal();

} // namespace cloudbake
