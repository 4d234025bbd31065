// cloudbake/strings.h — how numbers, sizes and durations are written in messages and
// summary lines, in one place for both programs.
#pragma once

#include <string>

namespace cloudbake {

// The shortest text that reads back as the same double ("0.1", "1e+300", "inf").
std::string formatNumber(double v);

// "1.5 MiB", "12.3 M" (voxels, samples), "850 ms" / "2.31 s" / "3m05s".
std::string formatBytes(double bytes);
std::string formatCount(double count);
std::string formatSeconds(double seconds);

} // namespace cloudbake
