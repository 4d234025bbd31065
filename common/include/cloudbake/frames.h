// cloudbake/frames.h — frame numbers and sequence file names, shared by `cloudbake --frames`
// and `cloudrender`'s sequences.
//
// A baked sequence is OUT_0001.vdb, OUT_0002.vdb … (cloudbake's naming, as Blender reads
// volume sequences); cloudrender names a sequence by a pattern whose run of '#' stands for
// the frame number zero-padded to the run's length (cloud_####.vdb, frame_####.png; Blender's
// own output-path convention).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace cloudbake {

constexpr int64_t kLastFrameNumber = 10000000;  // frame numbers are 0 … 1e7

struct FrameRange {
    int64_t first = 1, last = 1;
    int64_t count() const { return last - first + 1; }
};

// "A-B" or "A" with 0 <= A <= B <= 1e7; anything else is Error(Usage) naming `flag`.
FrameRange parseFrameRange(const std::string& text, const std::string& flag = "--frames");

// True when `path`'s file name holds a run of '#'.
bool isFramePattern(const std::string& path);

// The pattern with its (last) run of '#' replaced by `frame`, zero-padded to the run's length.
std::string framePath(const std::string& pattern, int64_t frame);

// The frames for which a file matching the pattern exists in its folder, ascending (the
// number may be longer than the run, as frame 12345 of ####).
std::vector<int64_t> findFrames(const std::string& pattern);

} // namespace cloudbake
