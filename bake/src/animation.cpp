// Frames of an animated bake (see animation.h).
#include "cloudbake/bake/animation.h"

#include "cloudbake/error.h"
#include "cloudbake/format/input.h"
#include "cloudbake/format/keys.h"
#include "cloudbake/signals.h"

#include <cerrno>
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

// What the signal handler reads: the one ledger of the process.
std::atomic<const FrameRange*> gRange{nullptr};
std::atomic<std::atomic<uint8_t>*> gDone{nullptr};

// Async-signal-safe text building (no allocation, no stdio).
struct SignalText {
    char buf[1024];
    size_t n = 0;
    void put(const char* s)
    {
        while (*s && n + 1 < sizeof buf) buf[n++] = *s++;
    }
    void put(int64_t v)
    {
        char d[24];
        int k = 0;
        if (v == 0) d[k++] = '0';
        while (v > 0 && k < 24) d[k++] = char('0' + v % 10), v /= 10;
        while (k > 0 && n + 1 < sizeof buf) buf[n++] = d[--k];
    }
};

// Append the ranges of frames whose done flag equals `want` ("1-3, 7"); returns how many.
template <typename Text>
int64_t ranges(Text& out, const FrameRange& r, const std::atomic<uint8_t>* done, bool want)
{
    int64_t count = 0, runs = 0;
    for (int64_t f = r.first; f <= r.last;) {
        if ((done[f - r.first].load(std::memory_order_relaxed) != 0) != want) {
            ++f;
            continue;
        }
        int64_t g = f;
        while (g + 1 <= r.last && (done[g + 1 - r.first].load(std::memory_order_relaxed) != 0) == want) ++g;
        if (runs++ > 0) out.put(", ");
        out.put(f);
        if (g > f) out.put("-"), out.put(g);
        count += g - f + 1;
        f = g + 1;
    }
    if (runs == 0) out.put("none");
    return count;
}

struct StringText {
    std::string s;
    void put(const char* t) { s += t; }
    void put(int64_t v) { s += std::to_string(v); }
};

extern "C" void reportMissingFrames(int fd)
{
    const FrameRange* r = gRange.load(std::memory_order_acquire);
    const std::atomic<uint8_t>* done = gDone.load(std::memory_order_acquire);
    if (!r || !done) return;
    SignalText t;
    t.put("cloudbake: interrupted: frames written: ");
    ranges(t, *r, done, true);
    t.put("; missing: ");
    ranges(t, *r, done, false);
    t.put("\n");
    ssize_t ignored = ::write(fd, t.buf, t.n);
    (void)ignored;
}

} // namespace

FrameLedger::FrameLedger(FrameRange range) : mRange(range), mDone(new std::atomic<uint8_t>[size_t(range.count())])
{
    for (int64_t i = 0; i < range.count(); ++i) mDone[size_t(i)].store(0, std::memory_order_relaxed);
    gDone.store(mDone.get(), std::memory_order_release);
    gRange.store(&mRange, std::memory_order_release);
    setInterruptReport(reportMissingFrames);
}

FrameLedger::~FrameLedger()
{
    setInterruptReport(nullptr);
    gRange.store(nullptr, std::memory_order_release);
    gDone.store(nullptr, std::memory_order_release);
}

void FrameLedger::markWritten(int64_t frame) { mDone[size_t(frame - mRange.first)].store(1, std::memory_order_release); }

std::string FrameLedger::status() const
{
    StringText t;
    t.put("frames written: ");
    ranges(t, mRange, mDone.get(), true);
    t.put("; missing: ");
    ranges(t, mRange, mDone.get(), false);
    return t.s;
}

} // namespace cloudbake::bake
