// Frame numbers and sequence names (see frames.h).
#include "cloudbake/frames.h"

#include "cloudbake/error.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <dirent.h>

namespace cloudbake {
namespace {

// The last run of '#' in the file name: [begin, end) in `path`, or begin == npos.
std::pair<size_t, size_t> hashRun(const std::string& path)
{
    const size_t slash = path.find_last_of('/');
    const size_t nameStart = slash == std::string::npos ? 0 : slash + 1;
    const size_t end = path.find_last_of('#');
    if (end == std::string::npos || end < nameStart) return {std::string::npos, 0};
    size_t begin = end;
    while (begin > nameStart && path[begin - 1] == '#') --begin;
    return {begin, end + 1};
}

} // namespace

FrameRange parseFrameRange(const std::string& text, const std::string& flag)
{
    auto bad = [&](const std::string& why) {
        throwUsage(flag + " " + text + ": " + why + ", expected A-B or A with 0 <= A <= B <= " +
                   std::to_string(kLastFrameNumber) + " (frame numbers)");
    };
    auto number = [&](const std::string& s) -> int64_t {
        if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos)
            bad("\"" + s + "\" is not a frame number");
        const int64_t v = std::strtoll(s.c_str(), nullptr, 10);
        if (v > kLastFrameNumber) bad("frame " + s + " is past the last frame number");
        return v;
    };
    const auto dash = text.find('-');
    FrameRange r;
    r.first = number(text.substr(0, dash));
    r.last = dash == std::string::npos ? r.first : number(text.substr(dash + 1));
    if (r.first > r.last) bad("the first frame is after the last");
    return r;
}

bool isFramePattern(const std::string& path) { return hashRun(path).first != std::string::npos; }

std::string framePath(const std::string& pattern, int64_t frame)
{
    const auto [begin, end] = hashRun(pattern);
    if (begin == std::string::npos) return pattern;
    char num[32];
    std::snprintf(num, sizeof num, "%0*lld", int(end - begin), static_cast<long long>(frame));
    return pattern.substr(0, begin) + num + pattern.substr(end);
}

std::vector<int64_t> findFrames(const std::string& pattern)
{
    std::vector<int64_t> out;
    const auto [begin, end] = hashRun(pattern);
    if (begin == std::string::npos) return out;
    const size_t slash = pattern.find_last_of('/');
    const std::string folder = slash == std::string::npos ? "." : pattern.substr(0, slash + 1);
    const size_t nameStart = slash == std::string::npos ? 0 : slash + 1;
    const std::string prefix = pattern.substr(nameStart, begin - nameStart), suffix = pattern.substr(end);
    const size_t width = end - begin;
    DIR* dir = opendir(folder.c_str());
    if (!dir) return out;
    while (const dirent* e = readdir(dir)) {
        const std::string name = e->d_name;
        if (name.size() < prefix.size() + width + suffix.size() || name.compare(0, prefix.size(), prefix) != 0 ||
            name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
            continue;
        const std::string digits = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
        if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
        if (digits.size() > width && digits[0] == '0') continue;  // not how the frame would be named
        const int64_t f = std::strtoll(digits.c_str(), nullptr, 10);
        if (framePath(pattern, f).substr(nameStart) == name) out.push_back(f);
    }
    closedir(dir);
    std::sort(out.begin(), out.end());
    return out;
}

} // namespace cloudbake
