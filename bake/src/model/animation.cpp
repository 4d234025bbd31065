// Frames of an animated bake (see animation.h).
#include "model/animation.h"

#include "cloudbake/bake/job.h"

#include "cloudbake/error.h"
#include "cloudbake/format/input.h"
#include "cloudbake/format/keys.h"
#include "cloudbake/signals.h"

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <unistd.h>

namespace cloudbake::bake {

const format::Animation& animationOf(const format::Input& in)
{
    return in.kind == format::InputKind::Template ? in.tmpl.animation : in.scene.animation;
}

std::optional<FrameRange> framesToBake(const format::Input& in, const std::string& framesFlag)
{
    const format::Animation& a = animationOf(in);
    FrameRange r;
    std::string where;
    if (!framesFlag.empty()) {
        r = parseFrameRange(framesFlag);
        where = "--frames " + framesFlag;
    } else if (a.present) {
        r = {a.first, a.last};
        const json::SourceRef& f = a.framesRef;
        where = f.file + ":" + std::to_string(f.loc.line) + ":" + std::to_string(f.loc.column) + ": " + f.pointer;
    } else {
        return std::nullopt;
    }
    if (r.count() > format::kMaxFrames)
        throwLimit(where + ": " + std::to_string(r.count()) + " frames, refused: at most " +
                   std::to_string(format::kMaxFrames) + " frames per run (bake a long sequence in several runs with --frames A-B)");
    return r;
}

FrameTime frameTime(const format::Animation& a, int64_t frame)
{
    FrameTime t;
    // Exact for the integers involved; the same double for a frame in any run.
    t.t = double(frame - a.first) / a.fps;
    t.wind = a.wind;
    t.evolution = a.evolution;
    return t;
}

namespace {

// What the signal handler reads: the one ledger of the process, and its file names split
// around the frame number ("out/c_" + 0042 + ".vdb"; variationPath()'s form).
std::atomic<const FrameRange*> gRange{nullptr};
std::atomic<std::atomic<uint8_t>*> gState{nullptr};
char gPrefix[4096], gSuffix[256];

// Async-signal-safe text building (no allocation, no stdio).
struct SignalText {
    char buf[4096];
    size_t n = 0;
    void put(const char* s)
    {
        while (*s && n + 1 < sizeof buf) buf[n++] = *s++;
    }
    void put(int64_t v, int width = 0)
    {
        char d[24];
        int k = 0;
        while ((v > 0 || k == 0) && k < 24) d[k++] = char('0' + v % 10), v /= 10;
        while (k < width && k < 24) d[k++] = '0';
        while (k > 0 && n + 1 < sizeof buf) buf[n++] = d[--k];
    }
};

// A frame counts as written when it was marked so, or was in flight and its file exists
// (access(2) is async-signal-safe).
bool written(const std::atomic<uint8_t>* state, const FrameRange& r, int64_t f)
{
    const uint8_t s = state[f - r.first].load(std::memory_order_acquire);
    if (s != 1) return s == 2;
    SignalText path;
    path.put(gPrefix);
    path.put(f, 4);
    path.put(gSuffix);
    path.buf[path.n] = 0;
    return ::access(path.buf, F_OK) == 0;
}

// Append the ranges of frames that are (want) or are not written ("1-3, 7"), or "none".
template <typename Text>
void ranges(Text& out, const FrameRange& r, const std::atomic<uint8_t>* state, bool want)
{
    int64_t runs = 0;
    for (int64_t f = r.first; f <= r.last;) {
        if (written(state, r, f) != want) {
            ++f;
            continue;
        }
        int64_t g = f;
        while (g + 1 <= r.last && written(state, r, g + 1) == want) ++g;
        if (runs++ > 0) out.put(", ");
        out.put(f);
        if (g > f) out.put("-"), out.put(g);
        f = g + 1;
    }
    if (runs == 0) out.put("none");
}

struct StringText {
    std::string s;
    void put(const char* t) { s += t; }
    void put(int64_t v) { s += std::to_string(v); }
};

extern "C" void reportMissingFrames(int fd)
{
    const FrameRange* r = gRange.load(std::memory_order_acquire);
    const std::atomic<uint8_t>* state = gState.load(std::memory_order_acquire);
    if (!r || !state) return;
    SignalText t;
    t.put("cloudbake: interrupted: frames written: ");
    ranges(t, *r, state, true);
    t.put("; missing: ");
    ranges(t, *r, state, false);
    t.put("\n");
    ssize_t ignored = ::write(fd, t.buf, t.n);
    (void)ignored;
}

} // namespace

FrameLedger::FrameLedger(FrameRange range, const std::string& output)
    : mRange(range), mState(new std::atomic<uint8_t>[size_t(range.count())])
{
    for (int64_t i = 0; i < range.count(); ++i) mState[size_t(i)].store(0, std::memory_order_relaxed);
    // variationPath(output, 0) = prefix + "_0000" + suffix: split around the number.
    const std::string zero = variationPath(output, 0);
    const size_t at = zero.rfind("0000");
    std::snprintf(gPrefix, sizeof gPrefix, "%s", zero.substr(0, at).c_str());
    std::snprintf(gSuffix, sizeof gSuffix, "%s", zero.substr(at + 4).c_str());
    gState.store(mState.get(), std::memory_order_release);
    gRange.store(&mRange, std::memory_order_release);
    setInterruptReport(reportMissingFrames);
}

FrameLedger::~FrameLedger()
{
    setInterruptReport(nullptr);
    gRange.store(nullptr, std::memory_order_release);
    gState.store(nullptr, std::memory_order_release);
}

void FrameLedger::markStarted(int64_t frame) { mState[size_t(frame - mRange.first)].store(1, std::memory_order_release); }
void FrameLedger::markWritten(int64_t frame) { mState[size_t(frame - mRange.first)].store(2, std::memory_order_release); }

std::string FrameLedger::status() const
{
    StringText t;
    t.put("frames written: ");
    ranges(t, mRange, mState.get(), true);
    t.put("; missing: ");
    ranges(t, mRange, mState.get(), false);
    return t.s;
}

} // namespace cloudbake::bake
