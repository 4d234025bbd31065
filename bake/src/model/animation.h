// model/animation.h — time in a bake: which frames a run bakes, the time
// of each, and what an interrupted sequence left undone.
//
// A template or scene with an `animation` section, or any input with `--frames A-B`, bakes
// the frames first … last as OUT_0001.vdb … (4 digits at least, the frame number: Blender's
// volume-sequence naming, the same as --variations'). Frame f shows the cloud at
// t = (f − animation.frames[0]) / fps seconds — the file's first frame, not the run's, so a
// frame has the same bytes whether it is baked alone or inside any range (and for any
// --threads: each frame is a bake of its own). The frames of a run are baked several at a
// time and written as each finishes (bake/job.cpp).
#pragma once

#include "cloudbake/bake/density.h"
#include "cloudbake/format/template.h"
#include "cloudbake/frames.h"

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace cloudbake::bake {

// `--frames A-B` or `--frames A` (cloudbake/frames.h).
using cloudbake::FrameRange;
using cloudbake::parseFrameRange;

// The animation section that governs the input: a template's own, or a scene's (a scene's
// templates' sections are ignored).
const format::Animation& animationOf(const format::Input& in);

// The frames to bake: --frames, else animation.frames; nullopt for one still grid.
// More than format::kMaxFrames frames is Error(Limit) naming where the range came from.
std::optional<FrameRange> framesToBake(const format::Input& in, const std::string& framesFlag);

// The time of frame f: (f − animation.frames[0]) / fps, with the wind and evolution.
FrameTime frameTime(const format::Animation& a, int64_t frame);

// Which frames of a range are written; reports what is missing when a run stops early
// (interruption through the signal handler, cloudbake/signals.h, or an error). A frame is
// missing, in flight (being baked or written: then its file decides, as the handler has
// removed the temporary ones) or written. One at a time per process (the signal handler
// reads it). `output` is the -o path; frame f's file is variationPath(output, f).
class FrameLedger {
public:
    FrameLedger(FrameRange range, const std::string& output);
    ~FrameLedger();
    FrameLedger(const FrameLedger&) = delete;
    FrameLedger& operator=(const FrameLedger&) = delete;

    void markStarted(int64_t frame);
    void markWritten(int64_t frame);
    // "frames written: 1-3, 7; missing: 4-6, 8-48" (ranges compressed).
    std::string status() const;

private:
    FrameRange mRange;
    std::unique_ptr<std::atomic<uint8_t>[]> mState;  // 0 missing, 1 in flight, 2 written
};

} // namespace cloudbake::bake
